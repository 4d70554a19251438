"""The tidy export of DESIGN.md: answers.csv, participants.csv, events.csv, playback.csv,
experiment.yaml,
definitions/v{N}.yaml (every version the exported sessions ran, and the current one),
manifest.json.

Deterministic (the same data give the same bytes, so archives can be checked by hash) and
streamed (rows are written as they are read, so a million answers need little memory).
Practice answers go to ``practice.csv`` with the same columns, so that answers.csv holds
exactly the trials that count.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import sqlalchemy as sa
from flask import current_app, has_app_context
from sqlalchemy.orm import Session

from app.models import (
    Answer,
    ClientEvent,
    ClipRecord,
    Experiment,
    MediaFile,
    Participant,
    Presentation,
)
from app.services import incomplete
from app.services.adaptive import Tracks, step_fields
from app.services.definitions import definition_of
from avlab_core import export_contract
from avlab_core.adaptive.spec import rule_of
from avlab_core.adaptive.staircase import Step
from avlab_core.definition import Definition, Trial
from avlab_core.exclusions import evaluate
from avlab_core.export_files import EXPORT_FORMAT, ExportedFile
from avlab_core.export_files import describe as _describe
from avlab_core.export_files import write_csv as _write_csv
from avlab_core.kinds import Context, kind_of
from avlab_core.playback import clip_rows


def answer_columns(definition: Definition) -> list[str]:
    """Return the header of answers.csv for this definition, in the contract's order."""
    return export_contract.answer_columns(
        definition.factor_names,
        definition.item_kinds,
        timed=definition.timed,
        adaptive=definition.adaptive,
    )


def participant_columns(definition: Definition) -> list[str]:
    """Return the header of participants.csv."""
    return export_contract.participant_columns(
        [q.id for q in definition.spec.demographics],
        viewing=definition.spec.requirements.viewing_distance is not None,
    )


def iso(value: datetime | None) -> str:
    """Format a timestamp as UTC ISO 8601 with milliseconds and a Z, or empty."""
    if value is None:
        return ""
    return (
        value.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%S.") + f"{value.microsecond // 1000:03d}Z"
    )


def _flag(value: bool | None) -> str:
    return "" if value is None else ("true" if value else "false")


def _fixed(value: float | None, decimals: int) -> str:
    return "" if value is None else f"{round(value, decimals):g}"


def _number(value: float | None) -> str:
    return _fixed(value, 1)


def answer_rows(
    definition: Definition,
    slug: str,
    public_id: str,
    p: Presentation,
    a: Answer,
    trial: Trial,
    step: Step | None = None,
) -> list[dict[str, str]]:
    """Return an answer's answers.csv rows by column name (one for most kinds; MUSHRA writes
    one per rated condition). ``excluded`` is left to ``exclusions.evaluate``; ``step`` is
    the answer's place on its adaptive block's track."""
    kind = kind_of(p.kind)
    ctx = Context(
        trial=trial,
        block=definition.block(p.block),
        drawn=p.drawn,
        level=step.level if step else None,
    )
    common = {
        "experiment": slug,
        "participant": public_id,
        "block": p.block,
        "kind": p.kind,
        "trial": p.trial,
        "position": str(p.position),
        "response": a.response or "",
        "rt_ms": _number(a.rt_ms),
        "replays": str(a.replays),
        "presented_at": iso(a.presented_at),
        "answered_at": iso(a.answered_at),
        **{f: trial.levels.get(f, "") for f in definition.factor_names},
        "onset_lag_ms": _number(a.onset_lag_ms),
        "played_to_end": _flag(a.played_to_end),
        "stalls": "" if a.stalls is None else str(a.stalls),
        "autoplay_blocked": _flag(a.autoplay_blocked),
        "exposures": "" if a.exposures is None else str(a.exposures),
        "interrupted": _flag(a.interrupted),
        "paused_ms": _number(a.paused_ms),
    }
    if definition.timed:
        common["timed_out"] = _flag(a.timed_out)
    levels = step_fields(step) if definition.adaptive else {}
    return [{**common, **fields, **levels} for fields in kind.export_rows(ctx, a.response)]


@dataclass(frozen=True)
class Kept:
    """Whose sessions an export holds: pilot and preview sessions only when asked for, and
    abandoned sessions (inactive since ``abandoned_before``) unless the study leaves them out
    (``app.services.incomplete``)."""

    include_pilot: bool = False
    abandoned_before: datetime = datetime.min.replace(tzinfo=UTC)
    exclude_abandoned: bool = False

    def where(self, query: sa.Select) -> sa.Select:
        """Narrow a query that joins ``Participant`` to the sessions kept."""
        if not self.include_pilot:
            query = query.where(Participant.pilot.is_(False))
        if self.exclude_abandoned:
            query = query.where(sa.not_(incomplete.abandoned(self.abandoned_before)))
        return query


def iter_answer_rows(
    session: Session,
    experiment: Experiment,
    *,
    practice: bool = False,
    kept: Kept = Kept(),
) -> Iterator[dict[str, str]]:
    """Yield the experiment's answer rows, by participant then session order.

    Each participant's rows are judged together by the study's exclusion rules (some rules
    look at the whole participant: catch trials failed, MUSHRA's hidden reference).
    """
    definition = definition_of(experiment)
    trials = {(t.block, t.id): t for ts in definition.trials.values() for t in ts}
    query = (
        sa.select(Participant.public_id, Participant.hearing_check, Presentation, Answer)
        .join(Presentation, Presentation.participant_id == Participant.id)
        .join(Answer, Answer.presentation_id == Presentation.id)
        .where(Participant.experiment_id == experiment.id, Presentation.practice == practice)
        .order_by(Participant.public_id, Presentation.seq)
        .execution_options(yield_per=2000)
    )
    query = kept.where(query)
    rows: list[dict[str, str]] = []
    judged: list[dict[str, Any]] = []
    current: tuple[str, str | None] | None = None
    tracks = Tracks(definition)
    for public_id, hearing_check, presentation, answer in session.execute(query):
        if current is not None and current[0] != public_id:
            yield from _judged(definition, rows, judged, current[1])
            rows, judged = [], []
            tracks = Tracks(definition)
        current = (public_id, hearing_check)
        step = tracks.add(
            presentation.block,
            presentation.trial,
            presentation.kind,
            answer.response,
            presentation.drawn,
        )
        for row in answer_rows(
            definition,
            experiment.slug,
            public_id,
            presentation,
            answer,
            trials[(presentation.block, presentation.trial)],
            step,
        ):
            rows.append(row)
            # What the rules read beyond the export's columns: the answer's media error
            # (the export keeps it in events.csv).
            judged.append({**row, "media_error": _flag(bool(answer.media_error))})
    if current is not None:
        yield from _judged(definition, rows, judged, current[1])


def _judged(
    definition: Definition,
    rows: list[dict[str, str]],
    judged: list[dict[str, Any]],
    hearing_check: str | None,
) -> Iterator[dict[str, str]]:
    reasons = evaluate(
        definition.spec.exclusions, judged, {"hearing_check": hearing_check or ""}, definition
    )
    for row, reason in zip(rows, reasons, strict=True):
        row["excluded"] = reason
        yield row


def iter_threshold_rows(
    session: Session, experiment: Experiment, *, kept: Kept = Kept()
) -> Iterator[list[str]]:
    """Yield thresholds.csv rows: each participant's adaptive tracks, folded in plan order."""
    definition = definition_of(experiment)
    adaptive = [b.id for b in definition.spec.blocks if rule_of(b) is not None]
    query = (
        sa.select(Participant.public_id, Presentation.block, Presentation.trial, Presentation.kind)
        .add_columns(Answer.response, Presentation.drawn)
        .join(Presentation, Presentation.participant_id == Participant.id)
        .join(Answer, Answer.presentation_id == Presentation.id)
        .where(Participant.experiment_id == experiment.id, Presentation.block.in_(adaptive))
        .order_by(Participant.public_id, Presentation.seq)
    )
    current, tracks = None, Tracks(definition)
    for public_id, block, trial, kind, response, drawn in session.execute(kept.where(query)):
        if current is not None and current != public_id:
            yield from tracks.threshold_rows(current)
            tracks = Tracks(definition)
        current = public_id
        tracks.add(block, trial, kind, response, drawn)
    if current is not None:
        yield from tracks.threshold_rows(current)


def iter_event_rows(
    session: Session, experiment: Experiment, *, kept: Kept = Kept()
) -> Iterator[list[str]]:
    """Yield events.csv rows: every client event, by participant then in the order it happened."""
    query = (
        sa.select(ClientEvent, Participant.public_id, Presentation.block, Presentation.trial)
        .join(Participant, Participant.id == ClientEvent.participant_id)
        .outerjoin(
            Presentation,
            sa.and_(
                Presentation.participant_id == ClientEvent.participant_id,
                Presentation.seq == ClientEvent.seq,
            ),
        )
        .where(Participant.experiment_id == experiment.id)
        # The runner sends a participant's events in the order they happened, so the order of
        # arrival is that order; ``at`` (moved onto the server's clock by each request's own
        # delay) can differ by a few milliseconds between events of the same moment.
        .order_by(Participant.public_id, ClientEvent.id)
        .execution_options(yield_per=2000)
    )
    query = kept.where(query)
    for event, public_id, block, trial in session.execute(query):
        yield [
            public_id,
            iso(event.at or event.created_at),
            event.kind,
            block or "",
            trial or "",
            json.dumps(event.detail, sort_keys=True, ensure_ascii=False) if event.detail else "",
        ]


def clip_ids_by_file(session: Session, experiment: Experiment) -> dict[str, str]:
    """Return the study's clip ids by their media file's public name (what the browser logs).

    Two clips of the same bytes share a file: the first id in alphabetical order names it.
    """
    query = (
        sa.select(ClipRecord.clip_id, MediaFile.sha256, MediaFile.extension)
        .join(MediaFile, MediaFile.id == ClipRecord.media_id)
        .where(ClipRecord.experiment_id == experiment.id)
        .order_by(ClipRecord.clip_id.desc())  # so that the first id is the one kept
    )
    return {
        MediaFile.name_of(sha256, extension): clip_id
        for clip_id, sha256, extension in session.execute(query)
    }


def iter_playback_rows(
    session: Session, experiment: Experiment, *, kept: Kept = Kept()
) -> Iterator[dict[str, str]]:
    """Yield playback.csv rows: every clip each answer's trial played (practice included),
    by participant, then seq, then playing order."""
    clip_ids = clip_ids_by_file(session, experiment)
    query = (
        sa.select(
            Participant.public_id,
            Presentation.block,
            Presentation.trial,
            Presentation.seq,
            Answer.playback,
        )
        .join(Presentation, Presentation.participant_id == Participant.id)
        .join(Answer, Answer.presentation_id == Presentation.id)
        .where(Participant.experiment_id == experiment.id)
        .order_by(Participant.public_id, Presentation.seq)
        .execution_options(yield_per=2000)
    )
    for public_id, block, trial, seq, playback in session.execute(kept.where(query)):
        yield from clip_rows(public_id, block, trial, seq, playback, clip_ids)


def _started(experiment: Experiment, kept: Kept) -> sa.Select:
    """Return the query of the participants of participants.csv: those who started, kept."""
    return kept.where(
        sa.select(Participant)
        .where(
            Participant.experiment_id == experiment.id,
            Participant.status.in_(("started", "completed", "screened_out", "timed_out")),
        )
        .order_by(Participant.public_id)
    )


def iter_participant_rows(
    session: Session, experiment: Experiment, *, kept: Kept = Kept()
) -> Iterator[list[str]]:
    """Yield one participants.csv row per participant who started."""
    from app.services.studies import version_at, versions_of

    versions = versions_of(session, experiment)
    definition = definition_of(experiment)
    questions = [q.id for q in definition.spec.demographics]
    viewing = definition.spec.requirements.viewing_distance is not None
    for p in session.scalars(_started(experiment, kept)):
        answers = p.demographics or {}
        # Three decimals of px per mm: 0.001 px/mm is 0.09 px across the card.
        estimate = [_fixed(p.px_per_mm, 3), _fixed(p.viewing_distance_cm, 1)] if viewing else []
        yield [
            p.public_id,
            *(str(answers.get(q, "")) for q in questions),
            iso(p.started_at),
            iso(p.completed_at),
            p.status,
            p.list_id or "",
            p.recruitment or "",
            p.external_id or "",
            p.study_id or "",
            p.session_id or "",
            _flag(p.pilot),
            str(version_at(versions, p.started_at, p.definition_sha256)),
            p.hearing_check or "",
            *estimate,
            _flag(incomplete.is_abandoned(p, kept.abandoned_before)),
        ]


def abandoned_minutes() -> int:
    """Return the app's ``ABANDONED_MINUTES`` (the monitor's too), or its default outside an
    app (the export is also written by scripts and the analysis' tests)."""
    if has_app_context():
        return int(
            current_app.config.get("ABANDONED_MINUTES", incomplete.DEFAULT_ABANDONED_MINUTES)
        )
    return incomplete.DEFAULT_ABANDONED_MINUTES


def write_export(
    session: Session, experiment: Experiment, out_dir: Path, *, include_pilot: bool = False
) -> list[ExportedFile]:
    """Write the self-describing export folder of one experiment; return what was written.

    Pilot and preview sessions are left out of every file unless ``include_pilot``;
    abandoned sessions are flagged in participants.csv, or left out of every file when the
    study says so (``app.services.incomplete``).
    """
    definition = definition_of(experiment)
    setting = incomplete.setting_of(experiment)
    minutes = abandoned_minutes()
    kept = Kept(
        include_pilot, incomplete.cutoff(minutes), exclude_abandoned=setting == incomplete.EXCLUDE
    )
    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    columns = answer_columns(definition)
    n = _write_csv(
        out_dir / "answers.csv",
        columns,
        iter_answer_rows(session, experiment, kept=kept),
    )
    files.append(_describe(out_dir / "answers.csv", n))
    n = _write_csv(
        out_dir / "practice.csv",
        columns,
        iter_answer_rows(session, experiment, practice=True, kept=kept),
    )
    files.append(_describe(out_dir / "practice.csv", n))
    n = _write_csv(
        out_dir / "participants.csv",
        participant_columns(definition),
        iter_participant_rows(session, experiment, kept=kept),
    )
    files.append(_describe(out_dir / "participants.csv", n))
    n = _write_csv(
        out_dir / "events.csv",
        export_contract.EVENT_COLUMNS,
        iter_event_rows(session, experiment, kept=kept),
    )
    files.append(_describe(out_dir / "events.csv", n))
    n = _write_csv(
        out_dir / "playback.csv",
        export_contract.PLAYBACK_CLIP_COLUMNS,
        iter_playback_rows(session, experiment, kept=kept),
    )
    files.append(_describe(out_dir / "playback.csv", n))
    if definition.adaptive:
        n = _write_csv(
            out_dir / "thresholds.csv",
            export_contract.THRESHOLD_COLUMNS,
            iter_threshold_rows(session, experiment, kept=kept),
        )
        files.append(_describe(out_dir / "thresholds.csv", n))
    (out_dir / "experiment.yaml").write_text(experiment.definition_yaml, encoding="utf-8")
    files.append(_describe(out_dir / "experiment.yaml", None))
    definitions = _write_definitions(session, experiment, kept, out_dir)
    files.extend(f for _, f in definitions)
    manifest: dict[str, Any] = {
        "format": EXPORT_FORMAT,
        "experiment": experiment.slug,
        "definition_sha256": experiment.definition_sha256,
        "definition_version": experiment.definition_version,
        "include_pilot": include_pilot,
        "incomplete_runs": {
            "setting": setting,
            "abandoned_after_minutes": minutes,
            "abandoned": _count_abandoned(session, experiment, kept),
        },
        "factors": list(definition.factor_names),
        "definitions": [
            {"version": version, "file": f.name, "sha256": f.sha256} for version, f in definitions
        ],
        "files": [f.__dict__ for f in files],
    }
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    return files


def versions_used(session: Session, experiment: Experiment, kept: Kept = Kept()) -> set[int]:
    """Return the definition versions the export's sessions ran (the ``definition_version``
    of participants.csv, each participant's version to the end) and the current one."""
    from app.services.studies import version_at, versions_of

    versions = versions_of(session, experiment)
    used = {experiment.definition_version}
    for p in session.scalars(_started(experiment, kept)):
        used.add(version_at(versions, p.started_at, p.definition_sha256))
    return used


def _write_definitions(
    session: Session, experiment: Experiment, kept: Kept, out_dir: Path
) -> list[tuple[int, ExportedFile]]:
    """Write ``definitions/v{N}.yaml`` for every version used, oldest first, so that an
    analyst can read the texts, questions and rules each participant's rows were made under
    (experiment.yaml is only the current one)."""
    from app.services.studies import version_texts

    texts = version_texts(session, experiment)
    folder = out_dir / "definitions"
    folder.mkdir(exist_ok=True)
    files = []
    for version in sorted(versions_used(session, experiment, kept)):
        name = f"definitions/v{version}.yaml"
        (out_dir / name).write_text(texts[version], encoding="utf-8")
        # The manifest names the file by its path in the folder (``verify_export`` opens it).
        files.append((version, replace(_describe(out_dir / name, None), name=name)))
    return files


def _count_abandoned(session: Session, experiment: Experiment, kept: Kept) -> int:
    """Return how many sessions of the export's scope are abandoned (flagged or left out)."""
    scope = Kept(kept.include_pilot, kept.abandoned_before)  # before leaving any out
    query = scope.where(
        sa.select(sa.func.count())
        .select_from(Participant)
        .where(
            Participant.experiment_id == experiment.id,
            incomplete.abandoned(kept.abandoned_before),
        )
    )
    return int(session.scalar(query) or 0)


def verify_export(out_dir: Path) -> list[str]:
    """Check an export folder against its manifest; return the problems (empty when intact)."""
    manifest = json.loads((out_dir / "manifest.json").read_text(encoding="utf-8"))
    problems = []
    for entry in manifest["files"]:
        path = out_dir / entry["name"]
        if not path.is_file():
            problems.append(f"{entry['name']}: missing")
        elif hashlib.sha256(path.read_bytes()).hexdigest() != entry["sha256"]:
            problems.append(f"{entry['name']}: SHA-256 does not match the manifest")
    return problems
