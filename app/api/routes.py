"""Participant JSON API. The personal token travels in the ``X-Avlab-Token`` header."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from flask import Response, current_app, jsonify, request, url_for

from app.api import bp
from app.api.openapi import openapi_document
from app.extensions import csrf, db, limiter
from app.jsonbody import BadJson, parse_strict
from app.media import MediaStore
from app.models import Participant
from app.refusals import BadRequest, Conflict, Forbidden, NotFound, TooLarge
from app.runner_payload import runner_document
from app.services import answers as answer_svc
from app.services import participants as participant_svc
from app.services.own_clips import make_due
from app.services.recruitment import completion_for

TOKEN_HEADER = "X-Avlab-Token"

# The API is not cookie-authenticated, so CSRF tokens add nothing; the header token and the
# Origin check below are what keep other sites out.
csrf.exempt(bp)


def _answer_limit() -> str:
    return current_app.config["RATELIMIT_TOKEN_PAGES"]


def _token_key() -> str:
    return request.headers.get(TOKEN_HEADER, "") or request.remote_addr or "anonymous"


@bp.before_request
def _check_origin() -> None:
    origin = request.headers.get("Origin")
    if origin and request.method != "GET" and urlsplit(origin).netloc != request.host:
        raise Forbidden("bad_origin", "requests from other sites are refused")


def _unknown_session() -> NotFound:
    return NotFound("unknown_session", f"no session for this {TOKEN_HEADER} token")


def _participant() -> Participant:
    participant = participant_svc.by_token(db.session, request.headers.get(TOKEN_HEADER, ""))
    if participant is None:
        raise _unknown_session()
    return participant


def _json_body() -> Any:
    if request.content_length and request.content_length > current_app.config["MAX_ANSWER_BYTES"]:
        raise TooLarge("too_large", "the request body is too large")
    if not request.is_json:
        raise BadRequest("bad_request", "the body must be JSON (Content-Type: application/json)")
    try:
        return parse_strict(request.get_data(cache=False))
    except BadJson as exc:
        raise BadRequest("bad_json", str(exc)) from None


def media_urls() -> Callable[[str], str]:
    """Return a function giving a stored file's URL from its name (routing is asked once,
    not per clip)."""
    prefix = url_for("main.media", name="-")[:-1]
    return lambda name: prefix + name


@bp.get("/session")
def session_state() -> Response:
    """Return the runner's document: blocks, the stored plan, what is answered."""
    participant = _participant()
    participant_svc.check_open(participant)
    participant_svc.time_out_if_due(db.session, participant)  # the runner then shows its page
    if participant.status not in ("started", "completed", "screened_out", "timed_out"):
        raise Conflict("not_started", "consent and the questions come first")
    # The hearing check's sounds of the attempt that is due are made now, not on the answer
    # path (docs/decisions.md).
    make_due(db.session, participant, MediaStore(Path(current_app.config["MEDIA_FOLDER"])))
    return jsonify(runner_document(db.session, participant, media_urls()))


@bp.post("/answers")
@limiter.limit(_answer_limit, key_func=_token_key)
def post_answer() -> tuple[Response, int]:
    """Store one answer (idempotent by its key); 201 when stored now, 200 when already."""
    body = _json_body()
    # The answer path reads plain values, not the ORM participant (see app.services.answers).
    state = answer_svc.answer_state(db.session, request.headers.get(TOKEN_HEADER, ""))
    if state is None:
        raise _unknown_session()
    recorded = answer_svc.record_answer(db.session, state, body)
    completion = None
    if recorded.completed:
        completion = completion_for(db.session.get(Participant, recorded.participant_id))
    body = {
        "answer_id": recorded.answer_id,
        "seq": recorded.seq,
        "stored": True,
        "duplicate": not recorded.created,
        "answered": recorded.answered,
        "total": recorded.total,
        "completed": recorded.completed,
        "completion": completion,
        "status": recorded.status,
    }
    return jsonify(body), 201 if recorded.created else 200


@bp.post("/events")
@limiter.limit(_answer_limit, key_func=_token_key)
def post_event() -> tuple[Response, int]:
    """Store a playback problem or another client event."""
    body = _json_body()
    participant = _participant()
    event = answer_svc.record_event(db.session, participant, body)
    return jsonify(event_id=event.id, stored=True), 201


@bp.post("/viewing_distance")
@limiter.limit(_answer_limit, key_func=_token_key)
def post_viewing_distance() -> tuple[Response, int]:
    """Store the viewing-distance estimate from the browser's measures; return it."""
    body = _json_body()
    found = participant_svc.record_viewing_distance(db.session, _participant(), body)
    return jsonify(
        px_per_mm=found.px_per_mm, viewing_distance_cm=found.viewing_distance_cm, stored=True
    ), 201


@bp.get("/openapi.json")
def openapi() -> Response:
    """Serve the OpenAPI document of this API."""
    return jsonify(openapi_document())
