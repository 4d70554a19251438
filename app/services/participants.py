"""Participants: links, consent, the start of a session (plan drawn and stored), progress."""

from __future__ import annotations

import secrets
from collections.abc import Callable, Mapping
from datetime import datetime, timedelta
from typing import Any, TypeVar

import sqlalchemy as sa
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.i18n import translate
from app.keys import seal
from app.models import (
    ClientEvent,
    Experiment,
    Participant,
    Presentation,
    RecruitmentLink,
    utcnow,
)
from app.refusals import Conflict, Gone, Invalid
from app.services.definitions import definition_for, definition_of
from avlab_core import viewing_distance as viewing
from avlab_core.design import build_plan, choose_list, new_seed
from avlab_core.kinds import AnswerInvalid, kind_of_block, normalise_question_answer

# Every caller needs the experiment's definition next: one statement for both (built at import).
BY_TOKEN = (
    sa.select(Participant)
    .where(Participant.token == sa.bindparam("token"))
    .options(sa.orm.joinedload(Participant.experiment))
)
TOKEN_BYTES = 24  # 192 bits from the OS's CSPRNG: guessing a link is hopeless
MAX_TOKEN_LENGTH = 64  # longer is no token of ours: refused before any query
T = TypeVar("T")


# The statuses of a session that is over: its end page is shown whatever the study's state.
ENDED = ("completed", "screened_out", "timed_out")


def seconds_left(
    started_at: datetime | None, limit_minutes: int | None, now: datetime | None = None
) -> float | None:
    """Return the seconds a session started at ``started_at`` has left (0 once over), or None
    for no limit (or no start yet).

    Measured on the server's clock from the stored start, never from what a browser says.
    Plain values, so the answer path (which reads no ORM object) applies the same rule.
    """
    if started_at is None or limit_minutes is None:
        return None
    deadline = started_at + timedelta(minutes=limit_minutes)
    return max(0.0, (deadline - (now or utcnow())).total_seconds())


def time_passed(
    started_at: datetime | None, limit_minutes: int | None, now: datetime | None = None
) -> bool:
    """Whether a session started at ``started_at`` has passed its time limit (in minutes)."""
    return seconds_left(started_at, limit_minutes, now) == 0


def time_limit_refusal() -> Gone:
    """Return the refusal of an answer (or a session) after the study's time limit."""
    return Gone("time_limit_passed", "The time for this study is over.", ended=True)


def time_out_if_due(session: Session, participant: Participant) -> bool:
    """Mark a started session past ``requirements.time_limit_minutes`` as ``timed_out``.

    Return whether the session is timed out (now or before). Called where a session is
    shown (its page, the runner's document), so a participant who comes back late sees the
    page that the time is over rather than a trial whose answer would be refused.
    """
    if participant.status == "timed_out":
        return True
    if participant.status != "started":
        return False
    limit = definition_for(participant).spec.requirements.time_limit_minutes
    if not time_passed(participant.started_at, limit):
        return False
    participant.status = "timed_out"
    session.commit()
    return True


def closed_to(*, is_open: bool, archived: bool, pilot: bool, status: str) -> Gone | None:
    """Return the refusal of a participant by a study closed to them, or None.

    An archived study has ended for everyone whose session is not over; a closed study takes
    no newcomers (an invited participant: a personal link not used yet, a new visitor of an
    open link), while those who have begun may finish. Pilots are the experimenters' own.
    Plain values, so the answer path (which reads no ORM object) applies the same rule.
    """
    if pilot or status in ENDED:
        return None
    if archived:
        return Gone("study_closed", "This study has ended.", ended=True)
    if not is_open and status == "invited":
        return Gone("study_closed", "This study is closed.", ended=False)
    return None


def check_open(participant: Participant) -> None:
    """Refuse (410 ``study_closed``) a participant whose study is closed to them."""
    experiment = participant.experiment
    refusal = closed_to(
        is_open=experiment.is_open,
        archived=experiment.archived_at is not None,
        pilot=participant.pilot,
        status=participant.status,
    )
    if refusal is not None:
        raise refusal


def new_token() -> str:
    """Return a fresh unguessable URL-safe token."""
    return secrets.token_urlsafe(TOKEN_BYTES)


def _retry_on_conflict(session: Session, attempt: Callable[[], T], tries: int = 8) -> T:
    """Run ``attempt`` (which commits) again when a concurrent writer took the same number."""
    for i in range(tries):
        try:
            return attempt()
        except IntegrityError:
            session.rollback()
            if i == tries - 1:
                raise
    raise AssertionError("unreachable")


def _claim(session: Session, column: sa.orm.InstrumentedAttribute[int], row_id: int, n: int) -> int:
    """Raise a counter of the experiment by ``n`` in this transaction; return its old value.

    The UPDATE comes first: it takes the row's lock (the database's write lock on SQLite)
    until the transaction ends, so concurrent writers are served one after the other and the
    value read back is this transaction's own.
    """
    session.execute(
        sa.update(Experiment).where(Experiment.id == row_id).values({column: column + n})
    )
    return int(session.scalar(sa.select(column).where(Experiment.id == row_id)) or 0) - n


def create_participants(session: Session, experiment: Experiment, n: int) -> list[Participant]:
    """Create ``n`` participants with personal links; return them."""
    if n < 1 or n > 100_000:
        raise ValueError("the number of participants must be between 1 and 100000")

    def attempt() -> list[Participant]:
        first = _claim(session, Experiment.participants_made, experiment.id, n) + 1
        made = [
            Participant(experiment=experiment, token=new_token(), public_id=f"P{first + i:04d}")
            for i in range(n)
        ]
        session.add_all(made)
        session.commit()
        return made

    return _retry_on_conflict(session, attempt)


def create_recruitment_link(
    session: Session, experiment: Experiment, quota: int | None = None
) -> RecruitmentLink:
    """Create an open link that mints one participant per visitor, up to ``quota``."""
    if quota is not None and quota < 1:
        raise ValueError("a quota must be at least 1")
    link = RecruitmentLink(experiment=experiment, token=new_token(), quota=quota)
    session.add(link)
    session.commit()
    return link


def join(
    session: Session,
    link: RecruitmentLink,
    *,
    external_id: str | None = None,
    known_token: str | None = None,
    recruitment: str | None = None,
    study_id: str | None = None,
    session_id: str | None = None,
) -> Participant:
    """Return the participant for a visitor of an open link, minting one if needed.

    A browser that already joined (``known_token`` from its cookie) or a recruiting-service id
    seen before (``external_id``) gets its own session back instead of a second one.
    ``recruitment``, ``study_id`` and ``session_id`` are the recruiting service's name and ids.
    """
    experiment = session.get(Experiment, link.experiment_id)
    assert experiment is not None
    if known_token:
        known = session.scalar(
            sa.select(Participant).where(
                Participant.token == known_token, Participant.recruitment_link_id == link.id
            )
        )
        if known is not None:
            return known
    if external_id:
        seen = session.scalar(
            sa.select(Participant).where(
                Participant.experiment_id == experiment.id, Participant.external_id == external_id
            )
        )
        if seen is not None:
            return seen
    refusal = closed_to(
        is_open=experiment.is_open,
        archived=experiment.archived_at is not None,
        pilot=False,
        status="invited",
    )
    if refusal is not None:
        raise refusal
    quota = link.quota if link.quota is not None else definition_of(experiment).spec.quota
    link_id, experiment_id = link.id, experiment.id

    def attempt() -> Participant:
        # One conditional UPDATE both checks and takes a place: under concurrent joins the
        # database serialises them on the link's row, so the quota holds exactly.
        claim = sa.update(RecruitmentLink).where(RecruitmentLink.id == link_id)
        if quota is not None:
            claim = claim.where(RecruitmentLink.minted < quota)
        if session.execute(claim.values(minted=RecruitmentLink.minted + 1)).rowcount != 1:
            session.rollback()
            raise Gone("study_full", "This study has all the participants it needs.")
        number = _claim(session, Experiment.participants_made, experiment_id, 1) + 1
        participant = Participant(
            experiment_id=experiment_id,
            token=new_token(),
            public_id=f"P{number:04d}",
            recruitment_link_id=link_id,
            external_id=external_id,
            recruitment=recruitment,
            study_id=study_id,
            session_id=session_id,
        )
        session.add(participant)
        session.commit()
        return participant

    return _retry_on_conflict(session, attempt)


def by_token(session: Session, token: str) -> Participant | None:
    """Return the participant whose personal token this is, or None."""
    if not token or len(token) > MAX_TOKEN_LENGTH:
        return None
    return session.scalar(BY_TOKEN, {"token": token})


def give_consent(session: Session, participant: Participant) -> None:
    """Record consent (once; a second call changes nothing); refused by a closed study."""
    check_open(participant)
    if participant.status == "invited":
        participant.status = "consented"
        participant.consented_at = utcnow()
        participant.last_seen_at = participant.consented_at
        session.commit()


def check_demographics(participant: Participant, answers: Mapping[str, Any]) -> dict[str, str]:
    """Validate the demographic answers against the definition; raise Invalid.

    The message is in the study's language and names each question by its text.
    """
    definition = definition_for(participant)
    language = definition.spec.language
    clean: dict[str, str] = {}
    problems = []
    for question in definition.spec.demographics:
        try:
            clean[question.id] = normalise_question_answer(question, answers.get(question.id))
        except AnswerInvalid as exc:
            problem = translate(language, exc.key, **exc.values) if exc.key else str(exc)
            problems.append(
                translate(language, "error.invalid_answer", question=question.text, problem=problem)
            )
    unknown = sorted(set(answers) - {q.id for q in definition.spec.demographics})
    if unknown:
        problems.append(
            translate(
                language,
                "error.invalid_answer",
                question=", ".join(unknown),
                problem=translate(language, "problem.unknown"),
            )
        )
    if problems:
        raise Invalid("invalid_demographics", "; ".join(problems))
    return clean


def start(
    session: Session,
    participant: Participant,
    demographics: Mapping[str, Any],
    *,
    user_agent: str | None = None,
    recent_minutes: int = 60,
) -> Participant:
    """Store the demographics, assign a list, draw the order and store it: the session starts.

    Starting twice (a second tab, a double click) returns the session already started.
    """
    check_open(participant)
    if participant.status in ("started", "completed"):
        return participant
    if participant.status != "consented":
        raise Conflict("consent_missing", "The consent has not been given yet.")
    clean = check_demographics(participant, demographics)
    experiment = participant.experiment
    definition = definition_of(experiment)
    participant_id = participant.id
    pilot = participant.pilot

    def attempt() -> Participant:
        # The start counter's lock orders concurrent starts of the experiment; read after it,
        # the participant's state is the latest (a second tab sees the first one's start).
        # A pilot takes the lock (a raise by 0) but no index: the real participants'
        # counterbalancing runs 0, 1, 2... whatever the experimenters tried in between.
        claimed = _claim(session, Experiment.sessions_started, experiment.id, 0 if pilot else 1)
        index = _pilot_index(session, experiment.id) if pilot else claimed
        current = session.execute(
            sa.select(Participant)
            .where(Participant.id == participant_id)
            .execution_options(populate_existing=True)
        ).scalar_one()
        if current.status in ("started", "completed"):
            session.rollback()
            return current
        list_id = choose_list(definition.list_ids(), list_load(session, experiment, recent_minutes))
        seed = new_seed()
        plan = build_plan(definition, seed=seed, participant_index=index, list_id=list_id)
        now = utcnow()
        current.participant_index = None if pilot else index
        current.list_id = list_id
        current.definition_sha256 = experiment.definition_sha256  # kept to the end
        current.seed = seed
        current.block_order = list(plan.block_order)
        current.choice_orders = {k: list(v) for k, v in plan.choice_orders.items()}
        current.demographics = clean
        seal(current)  # the demographics' HMAC, and the key the answers are chained under
        current.user_agent = (user_agent or "")[:512] or None
        current.status = "started"
        current.items = len(plan.items)
        current.answered = 0
        current.started_at = now
        current.last_seen_at = now
        kinds = {b.id: b.kind for b in definition.spec.blocks}
        session.add_all(
            Presentation(
                participant=current,
                seq=seq,
                block=item.block,
                trial=item.trial,
                kind=kind_of_block(kinds[item.block]).name,
                position=item.position,
                practice=item.practice,
                drawn=item.drawn,
            )
            for seq, item in enumerate(plan.items)
        )
        session.commit()
        return current

    return _retry_on_conflict(session, attempt)


def _pilot_index(session: Session, experiment_id: int) -> int:
    """Number the pilots' own plans: how many pilots of the experiment have started before."""
    return int(
        session.scalar(
            sa.select(sa.func.count())
            .select_from(Participant)
            .where(
                Participant.experiment_id == experiment_id,
                Participant.pilot.is_(True),
                Participant.started_at.is_not(None),
            )
        )
        or 0
    )


def list_load(session: Session, experiment: Experiment, recent_minutes: int) -> dict[str, int]:
    """Count, per list, the completed sessions plus those started in the last minutes."""
    since = utcnow() - timedelta(minutes=recent_minutes)
    rows = session.execute(
        sa.select(Participant.list_id, sa.func.count())
        .where(
            Participant.experiment_id == experiment.id,
            Participant.list_id.is_not(None),
            Participant.pilot.is_(False),  # pilots leave the real participants' lists balanced
            sa.or_(
                Participant.status == "completed",
                sa.and_(Participant.status == "started", Participant.started_at >= since),
            ),
        )
        .group_by(Participant.list_id)
    ).all()
    return {list_id: count for list_id, count in rows}


def progress(session: Session, participant: Participant) -> tuple[int, int]:
    """Return (answered, total) over the participant's stored plan.

    Read from the participant's counters (kept exact by ``record_answer``); ``session`` is
    not queried.
    """
    return participant.answered, participant.items


def record_viewing_distance(
    session: Session, participant: Participant, body: Any
) -> viewing.Estimate:
    """Store the viewing-distance estimate of a started session from the browser's measures.

    The estimate is computed here from the raw measures (``avlab_core.viewing_distance``);
    they are kept as a ``viewing_distance`` event (events.csv). A later measure replaces the
    stored estimate (a participant who reloads mid-measure measures again). Bad measures are
    refused (422 ``invalid_measure``, naming the field) and nothing is stored.
    """
    check_open(participant)
    if participant.status != "started":
        raise Conflict("not_started", "the session has not started yet")
    wanted = definition_for(participant).spec.requirements.viewing_distance
    if wanted is None:
        raise Invalid("invalid_measure", "this study asks for no viewing distance")
    if not isinstance(body, dict):
        raise Invalid("invalid_measure", "the body must be a JSON object")
    try:
        found = viewing.estimate(body, wanted.method, wanted.repetitions)
    except viewing.MeasureInvalid as exc:
        raise Invalid("invalid_measure", str(exc)) from None
    participant.px_per_mm = found.px_per_mm
    participant.viewing_distance_cm = found.viewing_distance_cm
    participant.last_seen_at = utcnow()
    detail = {
        "method": wanted.method,
        "card_width_px": body["card_width_px"],
        "px_per_mm": round(found.px_per_mm, 3),
    }
    if found.viewing_distance_cm is not None:
        detail["blind_spot_px"] = body["blind_spot_px"]
        detail["viewing_distance_cm"] = round(found.viewing_distance_cm, 1)
    session.add(ClientEvent(participant_id=participant.id, kind="viewing_distance", detail=detail))
    session.commit()
    return found
