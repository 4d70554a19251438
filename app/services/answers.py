"""Recording answers: validated, idempotent, one transaction each, in the stored order."""

from __future__ import annotations

import math
import re
from collections import namedtuple
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

import sqlalchemy as sa
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.driver_statements import DriverStatement
from app.integrity import CHAINED_FIELDS, link
from app.keys import keyring
from app.models import Answer, ClientEvent, Experiment, Participant, Presentation, utcnow
from app.refusals import BadRequest, Conflict, Gone, Invalid, NotFound, Unavailable
from app.services.adaptive import stored_track
from app.services.definitions import definition_by_hash, kept_text
from app.services.hearing import attempt_over, settle_attempt
from app.services.participants import (
    MAX_TOKEN_LENGTH,
    check_open,
    closed_to,
    time_limit_refusal,
    time_passed,
)
from app.services.plan import drop_unanswered
from avlab_core.definition import Definition
from avlab_core.export_contract import EVENT_KINDS
from avlab_core.kinds import AnswerInvalid, Context, kind_of
from avlab_core.playback import ClipInvalid, bounded_clips, checked_clips

# The answer path's statements, built once at import (building them is a good part of the
# cost of a request otherwise); values come as bound parameters. They are Core statements on
# the tables, run on the session's connection: an answer needs no ORM object, and loading
# one (with its experiment's definition text) was most of the cost of a request. The hot ones
# (the state, the move and the insert) run on the DBAPI cursor (``app.driver_statements``).
PARTICIPANT = Participant.__table__
PRESENTATION = Presentation.__table__
ANSWER = Answer.__table__
EXPERIMENT = Experiment.__table__
# What an answer needs, in one statement: the session's counters and state, the hash of its
# experiment's definition, and the one presentation that may be answered next.
STATE = (
    sa.select(
        PARTICIPANT.c.id,
        PARTICIPANT.c.status,
        PARTICIPANT.c.answered,
        PARTICIPANT.c["items"],
        PARTICIPANT.c.answer_chain,
        PARTICIPANT.c.chain_key,
        PARTICIPANT.c.public_id,
        PARTICIPANT.c.pilot,
        PARTICIPANT.c.started_at,
        # The text the session started under (kept to its end), else the study's current one.
        sa.func.coalesce(PARTICIPANT.c.definition_sha256, EXPERIMENT.c.definition_sha256).label(
            "definition_sha256"
        ),
        EXPERIMENT.c.is_open,
        EXPERIMENT.c.archived_at,
        PRESENTATION.c.id.label("presentation_id"),
        PRESENTATION.c.block,
        PRESENTATION.c.trial,
        PRESENTATION.c.kind,
        PRESENTATION.c.drawn,
    )
    .join(EXPERIMENT, EXPERIMENT.c.id == PARTICIPANT.c.experiment_id)
    .outerjoin(
        PRESENTATION,
        (PRESENTATION.c.participant_id == PARTICIPANT.c.id)
        & (PRESENTATION.c.seq == PARTICIPANT.c.answered),
    )
    .where(PARTICIPANT.c.token == sa.bindparam("token"))
)
STATE_ON_CURSOR = DriverStatement(STATE)
StateRow = namedtuple("StateRow", STATE.selected_columns.keys())  # noqa: PYI024
BY_KEY = (
    sa.select(ANSWER.c.id, PRESENTATION.c.seq, PRESENTATION.c.participant_id)
    .join(PRESENTATION, PRESENTATION.c.id == ANSWER.c.presentation_id)
    .where(ANSWER.c.idempotency_key == sa.bindparam("key"))
)
# The conditional UPDATE that gives this request its trial: it matches only while nobody else
# has answered ``seq``, and the database serialises it per participant.
MOVE = (
    sa.update(PARTICIPANT)
    .where(PARTICIPANT.c.id == sa.bindparam("participant"))
    .where(PARTICIPANT.c.answered == sa.bindparam("seq"))
    .values(
        answered=sa.bindparam("next"),
        answer_chain=sa.bindparam("chain"),
        last_seen_at=sa.bindparam("now"),
    )
)
MOVE_AND_COMPLETE = MOVE.values(
    status="completed", completed_at=sa.bindparam("now", type_=PARTICIPANT.c.completed_at.type)
)
# The answer row's columns but its id: what ``_answer_values`` gives (the chain added).
ANSWER_VALUES = tuple(c.name for c in ANSWER.c if not c.primary_key)


def _move_then_insert(move: sa.Update) -> sa.Insert:
    """Return the MOVE and the INSERT as one statement, for databases that take DML in WITH.

    The INSERT selects its row from what the UPDATE returned: no row when the MOVE matched
    nothing (a race lost), so the request sees no id, as it would see rowcount 0. One round
    trip and one statement fewer for every answer on PostgreSQL (bench/answer_vs_healthz.py);
    SQLite, which has no DML in WITH, runs the two statements.
    """
    moved = move.returning(PARTICIPANT.c.id).cte("moved")
    row = sa.select(
        *(sa.bindparam(f"answer_{name}", type_=ANSWER.c[name].type) for name in ANSWER_VALUES)
    ).select_from(moved)
    return sa.insert(ANSWER).from_select(list(ANSWER_VALUES), row).returning(ANSWER.c.id)


# PostgreSQL: the MOVE and the INSERT in one statement; SQLite: the MOVE (returning the row it
# moved, so that a lost race returns none) and then the INSERT.
MOVE_THEN_INSERT = {
    False: DriverStatement(_move_then_insert(MOVE)),
    True: DriverStatement(_move_then_insert(MOVE_AND_COMPLETE)),
}
MOVE_ONLY = {
    False: DriverStatement(MOVE.returning(PARTICIPANT.c.id)),
    True: DriverStatement(MOVE_AND_COMPLETE.returning(PARTICIPANT.c.id)),
}
# Every column but the id, named: compiled on its own, an INSERT would bind the id too.
INSERT_ON_CURSOR = DriverStatement(
    sa.insert(ANSWER)
    .values({name: sa.bindparam(name, type_=ANSWER.c[name].type) for name in ANSWER_VALUES})
    .returning(ANSWER.c.id)
)
KEY_PATTERN = re.compile(r"^[A-Za-z0-9_-]{8,64}$")
MAX_RT_MS = 24 * 3600 * 1000
# The browser measures paused_ms on its monotonic clock and the trial's span on its wall
# clock; the two may disagree by a few milliseconds (and presented_at is taken just before the
# pause clock starts), so a pause may exceed the span by this much before it is refused.
PAUSE_SLACK_MS = 1000
EARLIEST_TIME = datetime(2000, 1, 1, tzinfo=UTC)
LATEST_TIME = datetime(2100, 1, 1, tzinfo=UTC)


@dataclass(frozen=True)
class Trial:
    """The presentation an answer is for (plain values read with the session's state)."""

    id: int
    seq: int
    block: str
    trial: str
    kind: str
    drawn: str | None


@dataclass(frozen=True)
class AnswerState:
    """What storing an answer needs to know of its session, read in one statement."""

    token: str
    participant_id: int
    status: str
    answered: int
    items: int
    chain: str | None
    definition_sha256: str
    next_trial: Trial | None  # the presentation numbered ``answered``; None when all are
    chain_key: str | None = None  # the participant's integrity key id (app.keys)
    public_id: str = ""
    closed: Gone | None = None  # the study is closed to this participant (``closed_to``)
    started_at: datetime | None = None  # the session's start: its time limit counts from it


@dataclass(frozen=True)
class Recorded:
    """The stored answer, whether this request created it, and the session's state after it.

    Plain values, not ORM objects: after the commit they are read without another query.
    """

    answer_id: int
    seq: int
    created: bool
    completed: bool
    answered: int
    total: int
    status: str  # the session's status after the answer (``screened_out`` after a failed check)
    participant_id: int


def answer_state(session: Session, token: str) -> AnswerState | None:
    """Return the state of the session with this personal token, or None for no such session."""
    if not token or len(token) > MAX_TOKEN_LENGTH:
        return None
    rows = STATE_ON_CURSOR.execute(session.connection(), {"token": token})
    if not rows:
        return None
    row = StateRow(*rows[0])
    trial = (
        None
        if row.presentation_id is None
        else Trial(row.presentation_id, row.answered, row.block, row.trial, row.kind, row.drawn)
    )
    return AnswerState(
        token,
        row.id,
        row.status,
        row.answered,
        row.items,
        row.answer_chain,
        row.definition_sha256,
        trial,
        row.chain_key,
        row.public_id,
        closed_to(
            is_open=row.is_open,
            archived=row.archived_at is not None,
            pilot=row.pilot,
            status=row.status,
        ),
        row.started_at,
    )


def _definition(session: Session, state: AnswerState) -> Definition:
    """Return the session's definition; its text is read only the first time in a process."""
    return definition_by_hash(
        state.definition_sha256, lambda: kept_text(session, state.definition_sha256)
    )


def _parse_time(value: Any, field: str) -> datetime | None:
    if value is None:
        return None
    if not isinstance(value, str):
        raise Invalid("invalid_answer", f"{field} must be an ISO 8601 timestamp")
    try:
        parsed = datetime.fromisoformat(value.replace("Z", "+00:00"))
    except ValueError:
        raise Invalid("invalid_answer", f"{field} is not an ISO 8601 timestamp") from None
    parsed = parsed if parsed.tzinfo else parsed.replace(tzinfo=UTC)
    # A browser clock can be off by years, not by centuries: bounding the times keeps the shift
    # onto the server's clock (``_clock_offset``) inside what a datetime can hold.
    if not EARLIEST_TIME <= parsed <= LATEST_TIME:
        raise Invalid("invalid_answer", f"{field} is not between the years 2000 and 2100")
    return parsed


def _number(
    payload: dict[str, Any],
    field: str,
    *,
    low: float,
    high: float,
    integer: bool = False,
    default: Any = None,
) -> Any:
    value = payload.get(field, default)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise Invalid("invalid_answer", f"{field} must be a number")
    if integer and value != int(value):
        raise Invalid("invalid_answer", f"{field} must be a whole number")
    if not low <= value <= high:
        raise Invalid("invalid_answer", f"{field} must be between {low:g} and {high:g}")
    return int(value) if integer else float(value)


def _flag(payload: dict[str, Any], field: str) -> bool | None:
    value = payload.get(field)
    if value is not None and not isinstance(value, bool):
        raise Invalid("invalid_answer", f"playback.{field} must be true or false")
    return value


def record_answer(session: Session, state: AnswerState, payload: Any) -> Recorded:
    """Validate and store one answer; the same idempotency key sent again is stored once.

    ``state`` is the session's, from ``answer_state``. Refusals (nothing stored): 409
    ``already_answered`` for a second answer to a trial (another tab), 410 ``study_closed`` once
    the study is archived (``closed_to``), 409 ``out_of_order`` for
    an answer ahead of the first unanswered trial, 409 ``session_completed``, 404
    ``no_such_trial``, 422 ``invalid_answer``, 410 ``time_limit_passed`` once the study's
    ``requirements.time_limit_minutes`` have passed since the session's start (the session is
    then ``timed_out``).

    Answers are stored strictly in plan order, so the participant's ``answered`` counter is the
    one seq that may be answered next. The request that moves it (a conditional UPDATE, which
    the database serialises per participant) is the one that stores the answer; a racing
    duplicate finds it moved and answers as a replay. A fresh answer costs one statement
    after the state's on PostgreSQL (the UPDATE and the INSERT in one WITH), two on SQLite.
    """
    if state.closed is not None:
        raise state.closed
    if not isinstance(payload, dict):
        raise BadRequest("bad_request", "the body must be a JSON object")
    key = payload.get("idempotency_key")
    if not isinstance(key, str) or not KEY_PATTERN.match(key):
        raise Invalid(
            "invalid_answer", "idempotency_key must be 8 to 64 letters, digits, '-' or '_'"
        )
    seq = payload.get("seq")
    if state.status != "started" or seq != state.answered:
        existing = _answer_by_key(session, key)
        if existing is not None:
            return _replay(state, existing)
    if state.status == "completed":
        raise Conflict(
            "session_completed", "This session is complete; nothing more can be answered."
        )
    if state.status == "screened_out":
        raise Conflict("screened_out", "This session ended at the hearing check.")
    if state.status == "timed_out":
        raise time_limit_refusal()
    if state.status != "started":
        raise Conflict("not_started", "The session has not started yet.")
    _check_time(session, state)
    seq = _number(payload, "seq", low=0, high=10**6, integer=True)
    if seq is None:
        raise Invalid("invalid_answer", "seq (the trial's number in the session) is required")
    if seq >= state.items:
        raise NotFound("no_such_trial", f"this session has no trial number {seq}")
    if seq < state.answered:
        raise _already_answered(seq)
    if seq > state.answered:
        raise Conflict("out_of_order", f"trial number {state.answered} must be answered first")
    trial = state.next_trial
    if trial is None:
        raise NotFound("no_such_trial", f"this session has no trial number {seq}")
    values = _answer_values(_definition(session, state), trial, payload, key)
    values["chain"] = link(
        state.chain,
        _chained_fields(values, trial),
        key=_chain_key(state),
        start=state.public_id,
    )
    total = state.items
    completed = seq + 1 >= total
    now = values["received_at"]
    move = {
        "participant": state.participant_id,
        "seq": seq,
        "next": seq + 1,
        "chain": values["chain"],
        "now": now,
    }
    try:
        answer_id = _move_and_insert(session.connection(), move, values, completed=completed)
    except IntegrityError:
        answer_id = None
    if answer_id is None:
        session.rollback()
        return _after_race(session, state, key, seq)
    status = "completed" if completed else "started"
    definition = _definition(session, state)
    graded = kind_of(trial.kind).graded_attempts and attempt_over(
        session, state.participant_id, definition, trial.block, trial.trial
    )
    # An adaptive block's track, recomputed in this transaction with this answer: once its
    # staircases have stopped, the block's remaining items are dropped from the plan.
    track = (
        None if completed else stored_track(session, state.participant_id, definition, trial.block)
    )
    if graded or (track is not None and track.finished):
        # Grading may drop the later attempts (shortening the plan) or screen the participant
        # out; a plan shortened to what is answered is complete. Rare enough (the last answer
        # of an attempt, once or twice a session; the end of a track) for the ORM objects the
        # grading works on; the attempt's other answers cost one count (bench/profile_answer.py:
        # the ORM loads made every hearing-check answer cost 2-3 times an answer).
        participant = session.get(Participant, state.participant_id)
        assert participant is not None
        if graded:
            settle_attempt(session, participant, session.get(Presentation, trial.id))
        else:
            drop_unanswered(session, participant, trial.block)
        total = participant.items
        if participant.status == "started" and seq + 1 >= total:
            completed = True
            participant.status = "completed"
            participant.completed_at = now
        status = participant.status
    session.commit()
    return Recorded(answer_id, seq, True, completed, seq + 1, total, status, state.participant_id)


def _check_time(session: Session, state: AnswerState) -> None:
    """Refuse (410 ``time_limit_passed``) an answer after the session's time limit, and mark
    the session ``timed_out`` so that its page and export say so; the answer is not stored."""
    limit = _definition(session, state).spec.requirements.time_limit_minutes
    if not time_passed(state.started_at, limit):
        return
    # Conditional on "started": a session completed by a racing last answer stays completed.
    session.connection().execute(
        sa.update(PARTICIPANT)
        .where(PARTICIPANT.c.id == state.participant_id, PARTICIPANT.c.status == "started")
        .values(status="timed_out")
    )
    session.commit()
    raise time_limit_refusal()


def _move_and_insert(
    connection: sa.Connection, move: dict[str, Any], values: dict[str, Any], *, completed: bool
) -> int | None:
    """Move the session's counter past this answer and store it; None when the MOVE matched
    nothing (another request took the trial first). Raises IntegrityError for a key or trial
    stored meanwhile."""
    if connection.dialect.name == "postgresql":
        params = move | {f"answer_{name}": values[name] for name in ANSWER_VALUES}
        inserted = MOVE_THEN_INSERT[completed].execute(connection, params)
        return inserted[0][0] if inserted else None
    if not MOVE_ONLY[completed].execute(connection, move):
        return None
    return INSERT_ON_CURSOR.execute(connection, values)[0][0]


def _after_race(session: Session, state: AnswerState, key: str, seq: int) -> Recorded:
    """Answer a request that lost the race for its trial: a replay if it was its own key."""
    raced = _answer_by_key(session, key)
    if raced is not None:
        # The counters moved since ``state`` was read: the replay tells the ones after the race.
        return _replay(answer_state(session, state.token) or state, raced)
    raise _already_answered(seq)


def _already_answered(seq: int) -> Conflict:
    return Conflict(
        "already_answered", f"trial number {seq} already has an answer (from another tab?)"
    )


def _chain_key(state: AnswerState) -> bytes | None:
    """Return the HMAC key of the session's chain (None: an old unkeyed chain)."""
    try:
        return keyring().key(state.chain_key)
    except KeyError:
        # The key that sealed this session is not configured here (a node with another
        # key, or an old key dropped too early): storing would break the chain.
        raise Unavailable(
            "unavailable", "The server is misconfigured (integrity key); try again later."
        ) from None


def _chained_fields(values: dict[str, Any], trial: Trial) -> dict[str, Any]:
    """Return what the hash chain covers of an answer (``app.integrity.CHAINED_FIELDS``)."""
    row = {name: values.get(name) for name in CHAINED_FIELDS}
    row.update(seq=trial.seq, block=trial.block, trial=trial.trial)
    return row


def _answer_by_key(session: Session, key: str) -> sa.Row | None:
    """Return (id, seq, participant_id) of the answer stored under this key, if any."""
    return session.connection().execute(BY_KEY, {"key": key}).one_or_none()


def _replay(state: AnswerState, answer: sa.Row) -> Recorded:
    if answer.participant_id != state.participant_id:
        raise Conflict("key_reused", "this idempotency key belongs to another answer")
    return Recorded(
        answer.id,
        answer.seq,
        False,
        state.status == "completed",
        state.answered,
        state.items,
        state.status,
        state.participant_id,
    )


def _answer_values(
    definition: Definition, presentation: Trial, payload: dict[str, Any], key: str
) -> dict[str, Any]:
    """Validate an answer against its trial; return the answer row's column values."""
    block = definition.block(presentation.block)
    trial = definition.trial(presentation.block, presentation.trial)
    rules = getattr(block, "answer", None)
    timed_out = payload.get("timed_out", False)
    if not isinstance(timed_out, bool):
        raise Invalid("invalid_answer", "timed_out must be true or false")
    if timed_out and (rules is None or rules.time_limit_s is None):
        raise Invalid("invalid_answer", "this trial has no time limit to run out")
    response: str | None = None
    if not timed_out:
        try:
            response = kind_of(presentation.kind).normalise(
                Context(trial=trial, block=block, drawn=presentation.drawn), payload.get("response")
            )
        except AnswerInvalid as exc:
            raise Invalid("invalid_answer", str(exc)) from None
    max_replays = 10**6 if rules is None else rules.replays
    playback = payload.get("playback") or {}
    if not isinstance(playback, dict):
        raise Invalid("invalid_answer", "playback must be an object")
    if not kind_of(presentation.kind).plays_media:
        playback = {}
    received = utcnow()
    offset = _clock_offset(payload, received)
    answered_at = _parse_time(payload.get("answered_at"), "answered_at")
    presented_at = _parse_time(payload.get("presented_at"), "presented_at")
    media_error = playback.get("media_error")
    if media_error is not None and not isinstance(media_error, str):
        raise Invalid("invalid_answer", "playback.media_error must be text")
    interrupted = payload.get("interrupted")
    if interrupted is not None and not isinstance(interrupted, bool):
        raise Invalid("invalid_answer", "interrupted must be true or false")
    try:
        clips, clip_stalls = checked_clips(playback)
    except ClipInvalid as exc:
        raise Invalid("invalid_answer", str(exc)) from None
    # With per-clip entries the answer's stalls are every clip's (context clips stall too,
    # issue 19); a log without them (an older runner's) keeps its own count, the target's.
    claimed_stalls = _number(playback, "stalls", low=0, high=10**6, integer=True)
    stalls = clip_stalls if clips is not None else claimed_stalls
    if clips is not None:
        playback = bounded_clips(playback, clips)
    records = kind_of(presentation.kind).records
    paused_ms = _paused_ms(payload, presented_at, answered_at) if "paused_ms" in records else None
    return {
        "presentation_id": presentation.id,
        "idempotency_key": key,
        "response": response,
        "rt_ms": _number(payload, "rt_ms", low=0, high=MAX_RT_MS),
        "replays": _number(payload, "replays", low=0, high=max_replays, integer=True, default=0),
        "timed_out": timed_out,
        "presented_at": presented_at + offset if presented_at else None,
        "answered_at": answered_at + offset if answered_at else received,
        "received_at": received,
        "onset_lag_ms": _number(playback, "onset_lag_ms", low=-1e5, high=MAX_RT_MS),
        "played_to_end": _played_to_end(playback),
        "stalls": stalls,
        "autoplay_blocked": _flag(playback, "autoplay_blocked"),
        "media_error": media_error[:256] if media_error else None,
        "playback": _bounded_log(playback),
        "exposures": _number(payload, "exposures", low=0, high=10**6, integer=True)
        if "exposures" in records
        else None,
        "interrupted": interrupted if "interrupted" in records else None,
        "paused_ms": paused_ms,
    }


def _paused_ms(
    payload: dict[str, Any], presented_at: datetime | None, answered_at: datetime | None
) -> float | None:
    """Return the answer's ``paused_ms``: a number of milliseconds within the trial's span.

    A pause longer than the trial it is part of (``presented_at`` to ``answered_at``, both on
    the browser's clock) is a broken client, and its response time cannot be trusted either.
    """
    paused = _number(payload, "paused_ms", low=0, high=MAX_RT_MS)
    if paused is None or presented_at is None or answered_at is None:
        return paused
    span_ms = (answered_at - presented_at).total_seconds() * 1000
    if paused > span_ms + PAUSE_SLACK_MS:
        raise Invalid(
            "invalid_answer",
            f"paused_ms ({paused:g}) is longer than the trial it is part of "
            f"(presented_at to answered_at: {max(span_ms, 0):.0f} ms)",
        )
    return paused


def _played_to_end(playback: dict[str, Any]) -> bool | None:
    """Return the claim ``played_to_end`` only when the log holds its evidence.

    The evidence is the target's ``ended`` event in the playback log: an answer given while
    offline or after a failed load that claims an end it never logged is stored as false.
    """
    claimed = _flag(playback, "played_to_end")
    if claimed:
        events = playback.get("events")
        ended = isinstance(events, list) and any(
            isinstance(e, dict) and e.get("type") == "ended" for e in events
        )
        return ended
    return claimed


def _clock_offset(payload: dict[str, Any], received: datetime) -> timedelta:
    """Return how far the browser's clock is behind the server's (from ``sent_at``).

    Browser clocks can be minutes off, and a queued answer is sent long after it was given:
    shifting the browser's timestamps by (server receipt - browser send time) puts them on
    the server's clock, up to the network delay of one request.
    """
    sent = _parse_time(payload.get("sent_at"), "sent_at")
    return received - sent if sent else timedelta(0)


def _bounded_log(playback: dict[str, Any]) -> dict[str, Any]:
    events = playback.get("events")
    if isinstance(events, list) and len(events) > 500:
        playback = {**playback, "events": events[:500], "events_truncated": len(events)}
    return playback


def record_event(session: Session, participant: Participant, payload: Any) -> ClientEvent:
    """Store something the browser reports outside an answer (an interruption, a media error).

    An event carrying a ``key`` is stored once however often it is sent (the runner queues
    events like answers and retries them); ``at`` is moved onto the server's clock with
    ``sent_at`` as for answers.
    """
    check_open(participant)
    if not isinstance(payload, dict):
        raise BadRequest("bad_request", "the body must be a JSON object")
    kind = payload.get("kind")
    if kind not in EVENT_KINDS:
        raise Invalid("invalid_event", f"kind must be one of {', '.join(EVENT_KINDS)}")
    seq = _number(payload, "seq", low=0, high=10**6, integer=True)
    detail = payload.get("detail")
    if detail is not None and not isinstance(detail, dict):
        raise Invalid("invalid_event", "detail must be an object")
    key = payload.get("key")
    if key is not None and (not isinstance(key, str) or not KEY_PATTERN.match(key)):
        raise Invalid("invalid_event", "key must be 8 to 64 letters, digits, '-' or '_'")
    if key is not None:
        seen = session.scalar(sa.select(ClientEvent).where(ClientEvent.key == key))
        if seen is not None:
            return _own_event(seen, participant)
    received = utcnow()
    at = _parse_time(payload.get("at"), "at")
    event = ClientEvent(
        participant_id=participant.id,
        seq=seq,
        kind=kind,
        detail=detail,
        key=key,
        at=(at + _clock_offset(payload, received)) if at else received,
    )
    participant.last_seen_at = received
    session.add(event)
    try:
        session.commit()
    except IntegrityError:
        session.rollback()  # the same key won a race: the first copy is the event
        raced = session.scalar(sa.select(ClientEvent).where(ClientEvent.key == key))
        if raced is None:
            raise
        return _own_event(raced, participant)
    return event


def _own_event(event: ClientEvent, participant: Participant) -> ClientEvent:
    """Return an event found by its key, if it is this participant's (keys never cross)."""
    if event.participant_id != participant.id:
        raise Conflict("key_reused", "this idempotency key belongs to another event")
    return event
