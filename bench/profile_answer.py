"""Profile the answer path in one process, per kind: CPU per answer, its ratio to forced choice,
SQL statements per answer, and where the time goes.

    .venv/bin/python bench/profile_answer.py [--answers 100] [--rounds 5] [--pg URL]
                                             [--profile all|none|KIND]

The studies are the shipped examples, imported into one database: the tutor (forced choice,
pairwise and questionnaire; placeholder videos, its hearing check left out as in the load
bench), ``mos`` (rating), ``mushra``, ``abx`` (discrimination) and ``intelligibility``
(transcription), whose clips avlab makes at import. Simulated participants answer them through
the real participant API (``POST /api/answers`` on the Flask test client) with the bench's
own client behaviour: the response a kind gives to the browser's documents
(``bench.participants``, ``Kind.respond``) and the body the simulated outbox sends.

Only the request is timed (process CPU around the POST; the response is drawn before), so a
kind's figure is what the server spends on one answer of it (plus the test client's own
small, kind-independent share). The machine is shared and noisy: each round answers every
kind, the studies interleaved answer by answer, and a kind's ratio to forced choice is taken
within the round; the table gives the median over the rounds (and the rounds' range).
``--profile`` then runs one more round under pyinstrument and prints its call tree.
"""

from __future__ import annotations

import argparse
import random
import statistics
import sys
import tempfile
import time
from collections import Counter, defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sqlalchemy import event

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from avlab_core.kinds import kind_of  # noqa: E402
from bench.bench_load import _pg_url  # noqa: E402
from bench.participants import Behaviour, _response_for  # noqa: E402

# Example study -> what it is called here; the tutor's hearing check is left out (simulated
# participants cannot hear).
STUDIES = ("tutor", "mos", "mushra", "abx", "intelligibility")
BASELINE = "forced_choice"
TOKEN_HEADER = "X-Avlab-Token"


@dataclass
class Run:
    """One study's participants as the bench answers them."""

    name: str
    experiment_id: int
    demographics: dict[str, Any]
    token: str = ""
    doc: dict[str, Any] = field(default_factory=dict)
    todo: list[dict[str, Any]] = field(default_factory=list)


def _study_texts(folder: Path, names: list[str]) -> Iterator[tuple[str, Path]]:
    """Write each example's definition under ``folder``; yield (name, definition path)."""
    from app.demo import make_placeholder_media, with_placeholder_media, without_block
    from avlab_core.definition import load_definition

    for name in names:
        text = (ROOT / "examples" / name / "experiment.yaml").read_text(encoding="utf-8")
        study = folder / name
        study.mkdir(parents=True)
        if name == "tutor":
            # Its clips come from `avlab generate-tutor`; placeholder videos take their place.
            text = without_block(with_placeholder_media(text), "hearing")
            make_placeholder_media(
                load_definition(text), study, context_seconds=0.2, target_seconds=0.4
            )
        (study / "experiment.yaml").write_text(text, encoding="utf-8")
        yield name, study / "experiment.yaml"


def _demographics(definition: Any) -> dict[str, Any]:
    """Return demographic answers the study accepts (what the simulated participant types)."""
    from avlab_core.kinds.question import question_doc

    answers: dict[str, Any] = {}
    for question in definition.spec.demographics:
        doc = question_doc(question)
        answers[question.id] = {
            "yes_no": "yes",
            "text": "bench",
            "number": str(int(question.min if question.min is not None else 30)),
            "scale": str(int(question.min if question.min is not None else 1)),
            "choice": (doc["options"] or [{"id": "x"}])[0]["id"],
        }[question.type]
    return answers


def _prepare(app: Any, folder: Path, names: list[str]) -> list[Run]:
    """Import the example studies into the app's database; return one run per study."""
    from app.cli import upgrade_database
    from app.extensions import db
    from app.media import MediaStore
    from app.services.accounts import create_user
    from app.services.definitions import definition_of
    from app.services.experiments import import_experiment

    upgrade_database()
    owner = create_user(db.session, "bench", "bench-password")
    store = MediaStore(Path(app.config["MEDIA_FOLDER"]))
    runs = []
    for name, path in _study_texts(folder, names):
        started = time.perf_counter()
        experiment = import_experiment(db.session, path, owner=owner, store=store).experiment
        print(f"  imported {name} in {time.perf_counter() - started:.1f} s", flush=True)
        runs.append(Run(name, experiment.id, _demographics(definition_of(experiment))))
    return runs


def _new_participant(run: Run, client: Any) -> None:
    """Give the run a fresh started participant and its session document (not timed)."""
    from app.extensions import db
    from app.models import Experiment
    from app.services import participants as svc

    experiment = db.session.get(Experiment, run.experiment_id)
    (participant,) = svc.create_participants(db.session, experiment, 1)
    svc.give_consent(db.session, participant)
    svc.start(db.session, participant, run.demographics)
    run.token = participant.token
    run.doc = client.get("/api/session", headers={TOKEN_HEADER: run.token}).get_json()
    run.todo = [item for item in run.doc["items"] if not item["answered"]]


class Meter:
    """Answers the runs' items one at a time; CPU and statements are counted per kind."""

    def __init__(self, client: Any, engine: Any) -> None:
        self.client = client
        self.kind = ""
        self.cpu: dict[str, float] = defaultdict(float)
        self.answers: Counter[str] = Counter()
        self.statements: dict[str, Counter[str]] = defaultdict(Counter)
        self.behaviour = Behaviour()
        event.listen(engine, "before_cursor_execute", self._statement)
        self._count_driver_statements()

    def _count_driver_statements(self) -> None:
        """Count the statements the answer path runs on the DBAPI cursor too (engine events
        do not see them: app.driver_statements)."""
        from app.driver_statements import DriverStatement

        # Each meter wraps the original, so that the newest one counts (and nothing twice).
        execute = getattr(DriverStatement, "uncounted_execute", DriverStatement.execute)
        DriverStatement.uncounted_execute = execute  # type: ignore[attr-defined]
        meter = self

        def counted(statement: DriverStatement, connection: Any, params: Any) -> Any:
            meter._statement(connection, None, statement.sql(connection.dialect))
            return execute(statement, connection, params)

        DriverStatement.execute = counted  # type: ignore[method-assign]

    def _statement(self, conn: Any, cursor: Any, statement: str, *args: Any) -> None:
        if self.kind:
            self.statements[self.kind].update([statement.split()[0].upper()])

    def reset(self) -> None:
        """Forget what was counted so far."""
        self.cpu.clear()
        self.answers.clear()
        self.statements.clear()

    def answer(self, run: Run) -> str:
        """Answer the run's next item through the API; return its kind."""
        if not run.todo:
            _new_participant(run, self.client)
        item = run.todo.pop(0)
        # What the simulated outbox sends (bench.participants.run_participant), drawn before
        # the clock starts: the server's share is what is measured.
        body = {
            "idempotency_key": f"sim-{run.token[:10]}-{item['seq']:04d}",
            "seq": item["seq"],
            "response": _response_for(run.doc, item),
            "rt_ms": round(random.uniform(300, 2500), 1),
            "replays": 0,
            "playback": self.behaviour.playback,
        }
        kind = item["kind"]
        self.kind = kind
        started = time.process_time()
        reply = self.client.post("/api/answers", headers={TOKEN_HEADER: run.token}, json=body)
        self.cpu[kind] += time.process_time() - started
        self.kind = ""
        assert reply.status_code == 201, (kind, reply.get_json())
        self.answers[kind] += 1
        return kind


def _round(meter: Meter, runs: list[Run], answers: int) -> dict[str, float]:
    """Answer until every kind has ``answers`` answers, studies interleaved; ms CPU per kind."""
    meter.reset()
    busy = list(runs)
    for run in runs:
        if not run.doc:
            _new_participant(run, meter.client)
    # A study is done when each kind of its data has its answers (questionnaires and checks
    # count what they get along the way).
    kinds_of = {
        run.name: {i["kind"] for i in run.doc["items"] if kind_of(i["kind"]).study_data}
        for run in runs
    }
    while busy:
        for run in list(busy):
            meter.answer(run)
            if all(meter.answers[k] >= answers for k in kinds_of[run.name]):
                busy.remove(run)
    return {k: 1000 * meter.cpu[k] / n for k, n in meter.answers.items()}


@dataclass
class Measured:
    """What the rounds measured: ms CPU per answer per kind in each round, and the counts."""

    rounds: list[dict[str, float]]
    answers: Counter[str]
    statements: dict[str, Counter[str]]

    def ratios(self, kind: str) -> list[float]:
        """Return the kind's ratio to the baseline in each round that has both."""
        return [r[kind] / r[BASELINE] for r in self.rounds if BASELINE in r and kind in r]


def measure(client: Any, engine: Any, runs: list[Run], answers: int, rounds: int) -> Measured:
    """Warm the answer path up, then answer ``rounds`` rounds of ``answers`` per kind."""
    meter = Meter(client, engine)
    _round(meter, runs, max(3, answers // 10))  # fills the caches the first answers fill
    out = Measured([], Counter(), defaultdict(Counter))
    for _ in range(rounds):
        out.rounds.append(_round(meter, runs, answers))
        out.answers.update(meter.answers)
        for kind, seen in meter.statements.items():
            out.statements[kind].update(seen)
    return out


def main() -> None:
    """Run the rounds and print the table per kind (and the profile)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--answers", type=int, default=100, help="answers per kind per round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--pg")
    parser.add_argument(
        "--studies",
        default=",".join(STUDIES),
        help="the examples answered (the tutor holds the baseline, forced choice)",
    )
    parser.add_argument(
        "--profile",
        default="all",
        help="pyinstrument's call tree of one more round: all, none or one kind",
    )
    args = parser.parse_args()
    from app import create_app
    from app.extensions import db

    random.seed(20261211)
    folder = Path(tempfile.mkdtemp(prefix="avlab-profile-"))
    url = _pg_url(args.pg, "avlab_profile") if args.pg else f"sqlite:///{folder / 'p.sqlite3'}"
    app = create_app(
        {
            "SQLALCHEMY_DATABASE_URI": url,
            "MEDIA_FOLDER": str(folder / "media"),
            "TESTING": True,
            "SECRET_KEY": "p" * 40,
            "RATELIMIT_ENABLED": False,
        }
    )
    with app.app_context():
        print("studies:", flush=True)
        names = [n for n in args.studies.split(",") if n]
        unknown = sorted(set(names) - set(STUDIES))
        if unknown:
            raise SystemExit(f"--studies: no such example {unknown}; choose from {STUDIES}")
        runs = _prepare(app, folder / "studies", names)
        client = app.test_client()
        for run in runs:
            _new_participant(run, client)
            cpu = time.process_time()
            doc = client.get("/api/session", headers={TOKEN_HEADER: run.token}).get_json()
            cpu = time.process_time() - cpu
            print(
                f"  GET /api/session ({run.name}, {len(doc['items'])} items): "
                f"{1000 * cpu:.2f} ms CPU"
            )
        measured = measure(client, db.engine, runs, args.answers, args.rounds)
        print_table(measured)
        if args.profile != "none":
            _profile(Meter(client, db.engine), runs, args)


def print_table(measured: Measured) -> None:
    """Print ms CPU per answer and the ratio to forced choice, medians over the rounds."""
    print(
        f"\nanswer path per kind: {len(measured.rounds)} rounds; CPU ms per answer (median of "
        f"the rounds) and the ratio to {BASELINE} in the same round (median, min-max)"
    )
    print(f"{'kind':<16}{'answers':>8}{'ms CPU':>9}{'ratio':>8}{'range':>12}  statements/answer")
    for kind in sorted(measured.answers, key=lambda k: (k != BASELINE, k)):
        n = measured.answers[kind]
        ms = statistics.median(r[kind] for r in measured.rounds if kind in r)
        ratios = measured.ratios(kind)
        per = {s: round(c / n, 2) for s, c in sorted(measured.statements[kind].items())}
        ratio = f"{statistics.median(ratios):.2f}" if ratios else "-"
        spread = f"{min(ratios):.2f}-{max(ratios):.2f}" if ratios else "-"
        print(f"{kind:<16}{n:>8}{ms:>9.2f}{ratio:>8}{spread:>12}  {per}", flush=True)


def _profile(meter: Meter, runs: list[Run], args: argparse.Namespace) -> None:
    from pyinstrument import Profiler

    chosen = runs
    if args.profile != "all":
        chosen = [r for r in runs if args.profile in {i["kind"] for i in r.doc["items"]}]
        if not chosen:
            raise SystemExit(f"--profile: no study here has {args.profile!r} answers")
    profiler = Profiler()
    profiler.start()
    _round(meter, chosen, args.answers)
    profiler.stop()
    print(f"\npyinstrument, one more round ({args.profile}):")
    print(profiler.output_text(unicode=False, color=False, show_all=False))


if __name__ == "__main__":
    main()
