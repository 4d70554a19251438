"""Assigning participants to lists, and the counterbalanced on-screen order of the choices."""

from __future__ import annotations

from collections import Counter
from datetime import timedelta
from pathlib import Path

import sqlalchemy as sa

from app.extensions import db
from app.media import MediaStore
from app.models import Participant, utcnow
from app.services.experiments import import_experiment


def _variant(app, owner, tutor_dir: Path, tmp_path: Path, edit) -> object:
    folder = tmp_path / "variant"
    folder.mkdir()
    (folder / "media").symlink_to(tutor_dir / "media")
    text = edit((tutor_dir / "experiment.yaml").read_text(encoding="utf-8"))
    (folder / "experiment.yaml").write_text(text, encoding="utf-8")
    store = MediaStore(Path(app.config["MEDIA_FOLDER"]))
    return import_experiment(
        db.session, folder / "experiment.yaml", owner=owner, store=store
    ).experiment


def _with_lists(text: str) -> str:
    return text.replace(
        "block_order: fixed",
        "block_order: fixed\nlists:\n"
        "  - {id: full, blocks: [identification, preference, exit]}\n"
        "  - {id: short, blocks: [preference, exit]}",
    )


def test_new_participants_go_to_the_list_with_fewest_recent_sessions(
    app, owner, tutor_dir, tmp_path, participants
):
    study = _variant(app, owner, tutor_dir, tmp_path, _with_lists)
    tokens = [participants.started(study) for _ in range(6)]
    people = db.session.scalars(sa.select(Participant).order_by(Participant.id)).all()
    assert [p.list_id for p in people] == ["full", "short"] * 3
    short = next(p for p in people if p.list_id == "short")
    assert short.block_order == ["preference", "exit"]
    assert len(participants.session(tokens[1])["items"]) == 3 + 2
    # Sessions started long ago and never finished stop counting: "full" has two stale ones.
    for p in people:
        if p.list_id == "full" and p.participant_index in (0, 2):
            p.started_at = utcnow() - timedelta(hours=5)
    db.session.commit()
    participants.started(study)
    newest = db.session.scalars(sa.select(Participant).order_by(Participant.id.desc())).first()
    assert newest.list_id == "full"
    counts = Counter(p.list_id for p in db.session.scalars(sa.select(Participant)))
    assert counts == {"full": 4, "short": 3}


def test_counterbalanced_choice_order_rotates_and_keys_follow_the_screen(
    app, owner, tutor_dir, tmp_path, participants
):
    study = _variant(
        app,
        owner,
        tutor_dir,
        tmp_path,
        lambda t: t.replace("choice_order: fixed", "choice_order: counterbalanced"),
    )
    orders = []
    for _ in range(4):
        doc = participants.session(participants.started(study))
        choices = doc["blocks"][0]["choices"]
        assert [c["key"] for c in choices] == ["1", "2", "3", "4"]
        orders.append(tuple(c["id"] for c in choices))
    assert len(set(orders)) == 4
    for position in range(4):  # every label in every position once over four participants
        assert sorted(o[position] for o in orders) == ["angry", "happy", "neutral", "sad"]
