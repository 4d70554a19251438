"""Recording answers: validated, idempotent, one transaction each, in the stored order."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

import sqlalchemy as sa
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from app.errors import ApiError
from app.integrity import CHAINED_FIELDS, link
from app.models import Answer, ClientEvent, Participant, Presentation, utcnow
from app.services.definitions import definition_of
from app.services.hearing import settle_attempt
from app.services.participants import progress
from avlab_core.export_contract import EVENT_KINDS
from avlab_core.kinds import AnswerInvalid, Context, kind_of

# The answer path's statements, built once at import (building them is a good part of the
# cost of a request otherwise); values come as bound parameters.
INSERT_ANSWER = sa.insert(Answer).returning(Answer.id)
PRESENTATION = sa.select(Presentation).where(
    Presentation.participant_id == sa.bindparam("participant"),
    Presentation.seq == sa.bindparam("seq"),
)
# The conditional UPDATE that gives this request its trial: it matches only while nobody else
# has answered ``seq``, and the database serialises it per participant.
MOVE = (
    sa.update(Participant)
    .where(
        Participant.id == sa.bindparam("participant"), Participant.answered == sa.bindparam("seq")
    )
    .values(
        answered=sa.bindparam("next"),
        answer_chain=sa.bindparam("chain"),
        last_seen_at=sa.bindparam("now"),
    )
    .execution_options(synchronize_session=False)
)
MOVE_AND_COMPLETE = MOVE.values(
    status="completed", completed_at=sa.bindparam("now", type_=Participant.completed_at.type)
)
KEY_PATTERN = re.compile(r"^[A-Za-z0-9_-]{8,64}$")
MAX_RT_MS = 24 * 3600 * 1000
EARLIEST_TIME = datetime(2000, 1, 1, tzinfo=UTC)
LATEST_TIME = datetime(2100, 1, 1, tzinfo=UTC)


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


def _parse_time(value: Any, field: str) -> datetime | None:
    if value is None:
        return None
    if not isinstance(value, str):
        raise ApiError(422, "invalid_answer", f"{field} must be an ISO 8601 timestamp")
    try:
        parsed = datetime.fromisoformat(value.replace("Z", "+00:00"))
    except ValueError:
        raise ApiError(422, "invalid_answer", f"{field} is not an ISO 8601 timestamp") from None
    parsed = parsed if parsed.tzinfo else parsed.replace(tzinfo=UTC)
    # A browser clock can be off by years, not by centuries: bounding the times keeps the shift
    # onto the server's clock (``_clock_offset``) inside what a datetime can hold.
    if not EARLIEST_TIME <= parsed <= LATEST_TIME:
        raise ApiError(422, "invalid_answer", f"{field} is not between the years 2000 and 2100")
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
        raise ApiError(422, "invalid_answer", f"{field} must be a number")
    if integer and value != int(value):
        raise ApiError(422, "invalid_answer", f"{field} must be a whole number")
    if not low <= value <= high:
        raise ApiError(422, "invalid_answer", f"{field} must be between {low:g} and {high:g}")
    return int(value) if integer else float(value)


def _flag(payload: dict[str, Any], field: str) -> bool | None:
    value = payload.get(field)
    if value is not None and not isinstance(value, bool):
        raise ApiError(422, "invalid_answer", f"playback.{field} must be true or false")
    return value


def first_unanswered(session: Session, participant: Participant) -> Presentation | None:
    """Return the participant's first presentation without an answer, or None when done.

    Answers are stored in plan order, so it is the presentation numbered ``answered``.
    """
    return session.scalar(
        PRESENTATION, {"participant": participant.id, "seq": participant.answered}
    )


def record_answer(session: Session, participant: Participant, payload: Any) -> Recorded:
    """Validate and store one answer; the same idempotency key sent again is stored once.

    Refusals (nothing stored): 409 ``already_answered`` for a second answer to a trial (another
    tab), 409 ``out_of_order`` for an answer ahead of the first unanswered trial, 409
    ``session_completed``, 404 ``no_such_trial``, 422 ``invalid_answer``.

    Answers are stored strictly in plan order, so the participant's ``answered`` counter is the
    one seq that may be answered next. The request that moves it (a conditional UPDATE, which
    the database serialises per participant) is the one that stores the answer; a racing
    duplicate finds it moved and answers as a replay. A fresh answer costs three statements
    after the participant's lookup: the presentation, the UPDATE and the INSERT.
    """
    if not isinstance(payload, dict):
        raise ApiError(400, "bad_request", "the body must be a JSON object")
    key = payload.get("idempotency_key")
    if not isinstance(key, str) or not KEY_PATTERN.match(key):
        raise ApiError(
            422, "invalid_answer", "idempotency_key must be 8 to 64 letters, digits, '-' or '_'"
        )
    seq = payload.get("seq")
    if participant.status != "started" or seq != participant.answered:
        existing = _answer_by_key(session, key)
        if existing is not None:
            return _replay(session, participant, existing)
    if participant.status == "completed":
        raise ApiError(
            409, "session_completed", "This session is complete; nothing more can be answered."
        )
    if participant.status == "screened_out":
        raise ApiError(409, "screened_out", "This session ended at the hearing check.")
    if participant.status != "started":
        raise ApiError(409, "not_started", "The session has not started yet.")
    seq = _number(payload, "seq", low=0, high=10**6, integer=True)
    if seq is None:
        raise ApiError(422, "invalid_answer", "seq (the trial's number in the session) is required")
    if seq >= participant.items:
        raise ApiError(404, "no_such_trial", f"this session has no trial number {seq}")
    if seq < participant.answered:
        raise _already_answered(seq)
    if seq > participant.answered:
        raise ApiError(
            409, "out_of_order", f"trial number {participant.answered} must be answered first"
        )
    presentation = session.scalar(PRESENTATION, {"participant": participant.id, "seq": seq})
    if presentation is None:
        raise ApiError(404, "no_such_trial", f"this session has no trial number {seq}")
    values = _answer_values(participant, presentation, payload, key)
    values["chain"] = link(participant.answer_chain, _chained_fields(values, presentation))
    total = participant.items
    completed = seq + 1 >= total
    now = values["received_at"]
    moved = session.execute(
        MOVE_AND_COMPLETE if completed else MOVE,
        {
            "participant": participant.id,
            "seq": seq,
            "next": seq + 1,
            "chain": values["chain"],
            "now": now,
        },
    ).rowcount
    if moved != 1:
        session.rollback()
        return _after_race(session, participant, key, seq)
    try:
        # A Core INSERT: no ORM unit of work for a row this request never reads again.
        answer_id = session.execute(INSERT_ANSWER, values).scalar_one()
    except IntegrityError:
        session.rollback()
        return _after_race(session, participant, key, seq)
    if presentation.kind == "headphone_check":
        # Grading may drop the later attempts (shortening the plan) or screen the participant
        # out; a plan shortened to what is answered is complete.
        settle_attempt(session, participant, presentation)
        total = participant.items
        if participant.status == "started" and seq + 1 >= total:
            completed = True
            participant.status = "completed"
            participant.completed_at = now
    status = "completed" if completed else participant.status
    session.commit()
    return Recorded(answer_id, seq, True, completed, seq + 1, total, status)


def _after_race(session: Session, participant: Participant, key: str, seq: int) -> Recorded:
    """Answer a request that lost the race for its trial: a replay if it was its own key."""
    raced = _answer_by_key(session, key)
    if raced is not None:
        return _replay(session, participant, raced)
    raise _already_answered(seq)


def _already_answered(seq: int) -> ApiError:
    return ApiError(
        409, "already_answered", f"trial number {seq} already has an answer (from another tab?)"
    )


def _chained_fields(values: dict[str, Any], presentation: Presentation) -> dict[str, Any]:
    """Return what the hash chain covers of an answer (``app.integrity.CHAINED_FIELDS``)."""
    row = {name: values.get(name) for name in CHAINED_FIELDS}
    row.update(seq=presentation.seq, block=presentation.block, trial=presentation.trial)
    return row


def _answer_by_key(session: Session, key: str) -> Answer | None:
    return session.scalar(sa.select(Answer).where(Answer.idempotency_key == key))


def _replay(session: Session, participant: Participant, answer: Answer) -> Recorded:
    if answer.presentation.participant_id != participant.id:
        raise ApiError(409, "key_reused", "this idempotency key belongs to another answer")
    answered, total = progress(session, participant)
    return Recorded(
        answer.id,
        answer.presentation.seq,
        False,
        participant.status == "completed",
        answered,
        total,
        participant.status,
    )


def _answer_values(
    participant: Participant, presentation: Presentation, payload: dict[str, Any], key: str
) -> dict[str, Any]:
    """Validate an answer against its trial; return the answer row's column values."""
    definition = definition_of(participant.experiment)
    block = definition.block(presentation.block)
    trial = definition.trial(presentation.block, presentation.trial)
    rules = getattr(block, "answer", None)
    timed_out = payload.get("timed_out", False)
    if not isinstance(timed_out, bool):
        raise ApiError(422, "invalid_answer", "timed_out must be true or false")
    if timed_out and (rules is None or rules.time_limit_s is None):
        raise ApiError(422, "invalid_answer", "this trial has no time limit to run out")
    response: str | None = None
    if not timed_out:
        try:
            response = kind_of(presentation.kind).normalise(
                Context(trial=trial, block=block, first=presentation.first), payload.get("response")
            )
        except AnswerInvalid as exc:
            raise ApiError(422, "invalid_answer", str(exc)) from None
    max_replays = 10**6 if rules is None else rules.replays
    playback = payload.get("playback") or {}
    if not isinstance(playback, dict):
        raise ApiError(422, "invalid_answer", "playback must be an object")
    if not kind_of(presentation.kind).plays_media:
        playback = {}
    received = utcnow()
    offset = _clock_offset(payload, received)
    answered_at = _parse_time(payload.get("answered_at"), "answered_at")
    presented_at = _parse_time(payload.get("presented_at"), "presented_at")
    media_error = playback.get("media_error")
    if media_error is not None and not isinstance(media_error, str):
        raise ApiError(422, "invalid_answer", "playback.media_error must be text")
    interrupted = payload.get("interrupted")
    if interrupted is not None and not isinstance(interrupted, bool):
        raise ApiError(422, "invalid_answer", "interrupted must be true or false")
    records = kind_of(presentation.kind).records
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
        "stalls": _number(playback, "stalls", low=0, high=10**6, integer=True),
        "autoplay_blocked": _flag(playback, "autoplay_blocked"),
        "media_error": media_error[:256] if media_error else None,
        "playback": _bounded_log(playback),
        "exposures": _number(payload, "exposures", low=0, high=10**6, integer=True)
        if "exposures" in records
        else None,
        "interrupted": interrupted if "interrupted" in records else None,
    }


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
    if not isinstance(payload, dict):
        raise ApiError(400, "bad_request", "the body must be a JSON object")
    kind = payload.get("kind")
    if kind not in EVENT_KINDS:
        raise ApiError(422, "invalid_event", f"kind must be one of {', '.join(EVENT_KINDS)}")
    seq = _number(payload, "seq", low=0, high=10**6, integer=True)
    detail = payload.get("detail")
    if detail is not None and not isinstance(detail, dict):
        raise ApiError(422, "invalid_event", "detail must be an object")
    key = payload.get("key")
    if key is not None and (not isinstance(key, str) or not KEY_PATTERN.match(key)):
        raise ApiError(422, "invalid_event", "key must be 8 to 64 letters, digits, '-' or '_'")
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
        raise ApiError(409, "key_reused", "this idempotency key belongs to another event")
    return event
