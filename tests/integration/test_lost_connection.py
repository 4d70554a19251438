"""A database connection lost after a request's work is done does not fail the request.

A request that only reads (``GET /api/session``) leaves its transaction open until the app
context ends; when PostgreSQL goes away in between, the rollback at teardown failed, and the
failure came out of the WSGI server as a bare 500 after the reply was ready (CI caught one
during `test_faults.py`'s PostgreSQL stop). The reply stands; the connection is dropped and
the next request gets a fresh one.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import sqlalchemy as sa
from flask import Flask

from app.extensions import db
from tests.conftest import (
    ParticipantActions,
    database_url_for,
    import_study,
    make_app,
    valid_response,
)

pytestmark = pytest.mark.pg


@pytest.fixture
def pg_app(production_template: dict[str, Any], tmp_path: Path) -> Iterator[Flask]:
    if production_template["backend"] != "postgresql":
        # Never a skip: a run without PostgreSQL deselects it (`-m "not pg"`, make test-fast).
        raise RuntimeError("a server connection to lose needs PostgreSQL: set TEST_DATABASE_URL")
    app = make_app(database_url_for(production_template, tmp_path), tmp_path)
    yield app
    with app.app_context():
        db.engine.dispose()


def _in_own_context(call: Callable[[], Any]) -> Any:
    """Run ``call`` in a new thread: a request there gets its own app context, torn down at
    its end as under a real server (the test's thread may hold one open)."""
    out: dict[str, Any] = {}

    def run() -> None:
        try:
            out["value"] = call()
        except BaseException as exc:  # noqa: BLE001  (re-raised in the test's thread)
            out["error"] = exc

    thread = threading.Thread(target=run)
    thread.start()
    thread.join()
    if "error" in out:
        raise out["error"]
    return out["value"]


def _kill_request_connection(response: Any) -> Any:
    """Terminate the server process behind the request's open transaction."""
    pid = db.session.execute(sa.text("SELECT pg_backend_pid()")).scalar_one()
    other = sa.create_engine(db.engine.url, poolclass=sa.pool.NullPool)
    with other.connect() as conn:
        conn.execute(sa.text("SELECT pg_terminate_backend(:pid)"), {"pid": pid})
    other.dispose()
    return response


@pytest.fixture
def started_on_pg(pg_app: Flask, tutor_dir: Path) -> tuple[Flask, str]:
    """The tutor study on PostgreSQL and a participant who has started it."""
    from app.services.accounts import create_user

    with pg_app.app_context():
        owner = create_user(db.session, "experimenter", "correct horse battery")
        study = import_study(pg_app, tutor_dir, owner)
        actions = ParticipantActions(pg_app.test_client())
        token = actions.started(study)
        db.session.remove()
    return pg_app, token


def _session_getter(app: Flask, token: str) -> Callable[[], Any]:
    """Return a call of GET /api/session as the participant (run it in its own context)."""
    client = app.test_client()
    return lambda: client.get("/api/session", headers={"X-Avlab-Token": token})


def test_a_read_whose_connection_dies_before_teardown_still_answers(
    started_on_pg: tuple[Flask, str],
):
    app, token = started_on_pg
    get_session = _session_getter(app, token)
    app.after_request_funcs.setdefault(None, []).append(_kill_request_connection)
    response = _in_own_context(get_session)
    assert response.status_code == 200
    assert response.get_json()["items"]
    app.after_request_funcs[None].remove(_kill_request_connection)
    assert _in_own_context(get_session).status_code == 200  # a fresh connection


def test_a_connection_lost_mid_request_answers_503_and_the_next_request_works(
    started_on_pg: tuple[Flask, str],
):
    app, token = started_on_pg
    get_session = _session_getter(app, token)

    def kill_first() -> None:
        _kill_request_connection(None)

    app.before_request_funcs.setdefault(None, []).append(kill_first)
    response = _in_own_context(get_session)
    app.before_request_funcs[None].remove(kill_first)
    assert response.status_code == 503
    assert response.get_json()["error"] == "unavailable"
    assert response.headers["Retry-After"] == "5"
    assert _in_own_context(get_session).status_code == 200


def test_an_answer_whose_connection_was_lost_is_refused_503_and_stored_once_when_resent(
    started_on_pg: tuple[Flask, str],
):
    # The answer path runs its statements on the DBAPI cursor (app.driver_statements): a
    # dropped connection there must come out as the 503 that tells the outbox to resend.
    app, token = started_on_pg
    client = app.test_client()
    actions = ParticipantActions(client)
    doc = _in_own_context(lambda: actions.session(token))
    item = next(i for i in doc["items"] if not i["answered"])

    def kill_first() -> None:
        _kill_request_connection(None)

    def send() -> Any:
        return actions.answer(token, item["seq"], valid_response(doc, item), key="lost-0001-key")

    app.before_request_funcs.setdefault(None, []).append(kill_first)
    refused = _in_own_context(send)
    app.before_request_funcs[None].remove(kill_first)
    assert refused.status_code == 503, refused.get_json()
    assert refused.headers["Retry-After"] == "5"
    stored = _in_own_context(send)
    assert stored.status_code == 201, stored.get_json()
    again = _in_own_context(send)
    assert again.status_code == 200 and again.get_json()["duplicate"] is True
    with app.app_context():
        keys = db.session.execute(
            sa.text("SELECT count(*) FROM answer WHERE idempotency_key = 'lost-0001-key'")
        ).scalar_one()
    assert keys == 1
