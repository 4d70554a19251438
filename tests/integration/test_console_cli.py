"""The console's actions as commands: the command line acts as the instance's administrator
and writes the same audit log."""

from __future__ import annotations

import csv

import sqlalchemy as sa

from app.extensions import db
from app.models import AuditEntry, Experiment, ExperimentShare, Participant, User
from app.services.accounts import create_user
from tests.integration.test_cli import _run


def test_console_commands(app, tutor, participants, tmp_path, client):
    made = _run(app, "create-user", "boss", "--admin", input="a long enough password\n")
    assert made.exit_code == 0 and "administrator" in made.output
    assert db.session.scalar(sa.select(User.is_admin).where(User.username == "boss")) is True
    create_user(db.session, "vera", "a long enough password")

    assert _run(app, "share", "tutor", "vera", "--role", "viewer").exit_code == 0
    assert db.session.scalar(sa.select(ExperimentShare.role)) == "viewer"
    wrong = _run(app, "share", "tutor", "nobody", "--role", "editor")
    assert wrong.exit_code != 0 and "no account 'nobody'" in wrong.output

    assert _run(app, "recruitment", "tutor", "--close").exit_code == 0
    db.session.expire_all()
    assert tutor.is_open is False
    assert _run(app, "recruitment", "tutor", "--open").exit_code == 0

    pilot = _pilot(tutor)
    participants.consent_and_start(pilot)
    participants.complete(pilot)
    real = participants.started(tutor)
    participants.complete(real)
    out = tmp_path / "plain"
    assert _run(app, "export", "tutor", "--out", str(out)).exit_code == 0
    assert {r["participant"] for r in _csv(out / "answers.csv")} == {"P0001"}
    full = tmp_path / "full"
    assert _run(app, "export", "tutor", "--out", str(full), "--include-pilot").exit_code == 0
    rows = _csv(full / "participants.csv")
    assert {(r["participant"], r["pilot"]) for r in rows} == {
        ("pilot-001", "true"),
        ("P0001", "false"),
    }

    gone = _run(app, "delete-participant", "tutor", "P0001")
    assert gone.exit_code == 0 and "deleted P0001: 54 answers" in gone.output, gone.output
    missing = _run(app, "delete-participant", "tutor", "P0001")
    assert missing.exit_code != 0 and "no participant 'P0001'" in missing.output

    assert _run(app, "archive", "tutor").exit_code == 0
    db.session.expire_all()
    assert tutor.archived_at is not None and tutor.is_open is False

    refused = _run(app, "delete-experiment", "tutor")
    assert refused.exit_code != 0 and "nothing deleted" in refused.output
    assert db.session.scalar(sa.select(Experiment.id)) is not None
    assert _run(app, "delete-experiment", "tutor", "--yes").exit_code == 0
    assert db.session.scalar(sa.select(sa.func.count()).select_from(Participant)) == 0
    log = db.session.scalars(sa.select(AuditEntry).order_by(AuditEntry.id)).all()
    assert {e.actor_name for e in log} == {"(command line)"}
    assert [e.action for e in log][-3:] == ["participant.delete", "study.archive", "study.delete"]


def _pilot(tutor):
    from app.services.pilot import start_pilot

    return start_pilot(db.session, tutor, actor=None).token


def _csv(path):
    with open(path, encoding="utf-8") as fh:
        return list(csv.DictReader(fh))
