"""The answer path's statements on the DBAPI cursor give what SQLAlchemy's execution gives.

``app.driver_statements`` runs compiled Core statements on the cursor of the session's
connection; these tests hold it to ``Connection.execute``: the same rows with the same typed
values (timezone-aware timestamps, JSON, booleans), on SQLite and PostgreSQL, and driver errors
as SQLAlchemy's exceptions, with nothing stored.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

import pytest
import sqlalchemy as sa
from flask import Flask

from app.driver_statements import DriverStatement
from app.extensions import db
from app.models import Answer
from app.services import answers as answer_svc
from tests.conftest import ParticipantActions, valid_response

ANSWER = Answer.__table__
ANSWER_ROW = sa.select(
    ANSWER.c.id,
    ANSWER.c.response,
    ANSWER.c.presented_at,
    ANSWER.c.received_at,
    ANSWER.c.played_to_end,
    ANSWER.c.playback,
).where(ANSWER.c.idempotency_key == sa.bindparam("key"))


def _answered(app: Flask, tutor: Any, participants: ParticipantActions) -> tuple[str, str]:
    token = participants.started(tutor)
    doc = participants.session(token)
    item = next(i for i in doc["items"] if i["kind"] == "forced_choice")
    while not item["answered"]:
        first = next(i for i in doc["items"] if not i["answered"])
        reply = participants.answer(token, first["seq"], valid_response(doc, first))
        assert reply.status_code == 201, reply.get_json()
        doc = participants.session(token)
        item = next(i for i in doc["items"] if i["seq"] == item["seq"])
    return token, f"key-{token[:8]}-{item['seq']:04d}"


def test_rows_and_types_are_those_of_connection_execute(app, tutor, participants):
    token, key = _answered(app, tutor, participants)
    with app.app_context():
        connection = db.session.connection()
        expected = connection.execute(ANSWER_ROW, {"key": key}).one()
        (got,) = DriverStatement(ANSWER_ROW).execute(connection, {"key": key})
        assert got == tuple(expected)
        assert got[2] == datetime(2026, 12, 11, 10, 0, tzinfo=UTC)  # presented_at, aware
        assert got[3].tzinfo is not None
        assert isinstance(got[5], dict) and got[5]["played_to_end"] is True
        assert got[4] is True
        state = connection.execute(answer_svc.STATE, {"token": token}).one()
        assert answer_svc.STATE_ON_CURSOR.execute(connection, {"token": token}) == [tuple(state)]
        assert answer_svc.STATE_ON_CURSOR.execute(connection, {"token": "no-such"}) == []


def test_a_driver_error_is_sqlalchemys_and_stores_nothing(app, tutor, participants):
    _, key = _answered(app, tutor, participants)
    with app.app_context():
        connection = db.session.connection()
        row = connection.execute(sa.select(ANSWER).where(ANSWER.c.idempotency_key == key)).one()
        values = {name: getattr(row, name) for name in answer_svc.ANSWER_VALUES}
        before = connection.execute(sa.select(sa.func.count()).select_from(ANSWER)).scalar()
        with pytest.raises(sa.exc.IntegrityError):
            answer_svc.INSERT_ON_CURSOR.execute(connection, values)  # the same key again
        db.session.rollback()
        after = db.session.execute(sa.select(sa.func.count()).select_from(ANSWER)).scalar()
        assert after == before


def test_statements_with_expanding_parameters_are_refused():
    statement = DriverStatement(
        sa.select(ANSWER.c.id).where(ANSWER.c.id.in_(sa.bindparam("ids", expanding=True)))
    )
    with pytest.raises(ValueError, match="plainly named"):
        statement.sql(sa.create_engine("sqlite://").dialect)
