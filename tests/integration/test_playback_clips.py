"""Every clip's playback in an answer (issue 19): stored, totalled, refused when malformed,
exported one row per clip in playback.csv (SQLite and PostgreSQL)."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import sqlalchemy as sa

from app.export import write_export
from app.extensions import db
from avlab_core.export_contract import PLAYBACK_CLIP_COLUMNS
from tests.conftest import PLAYED_EVENTS


def _file(url: str) -> str:
    return url.rsplit("/", 1)[-1]


def _log(item: dict[str, Any], stalls: list[int]) -> dict[str, Any]:
    """A runner's log of an item: each of its clips played, with these stalls each."""
    clips = [
        {
            "file": _file(clip["url"]),
            "role": "target" if clip.get("target") else "context",
            "onset_lag_ms": 15.5,
            "stalls": n,
            "stalled_ms": 250.0 * n,
            "played_to_end": True,
            "error": None,
        }
        for clip, n in zip(item["clips"], stalls, strict=True)
    ]
    return {
        "onset_lag_ms": 15.5,
        "played_to_end": True,
        "stalls": stalls[-1],  # an older runner's count: the target's only
        "autoplay_blocked": False,
        "events": PLAYED_EVENTS,
        "clips": clips,
    }


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, encoding="utf-8", newline="") as fh:
        return list(csv.DictReader(fh))


def test_every_clip_is_exported_and_its_stalls_counted(tutor, participants, tmp_path):
    token = participants.started(tutor)
    items = [i for i in participants.session(token)["items"] if len(i.get("clips") or ()) >= 2]
    first, second = items[0], items[1]
    stalls = [6] + [0] * (len(first["clips"]) - 1)  # the context clip stalled, not the target
    reply = participants.answer(token, first["seq"], "sad", playback=_log(first, stalls))
    assert reply.status_code == 201, reply.get_json()
    for item in participants.session(token)["items"]:
        if item["seq"] >= second["seq"]:
            break
        if item["seq"] > first["seq"]:
            assert participants.answer(token, item["seq"], "sad").status_code == 201
    reply = participants.answer(
        token, second["seq"], "sad", playback=_log(second, [1] * len(second["clips"]))
    )
    assert reply.status_code == 201, reply.get_json()
    stored = db.session.execute(
        sa.text(
            "SELECT p.seq, a.stalls FROM answer a JOIN presentation p ON p.id = a.presentation_id"
            " WHERE p.seq IN (:a, :b) ORDER BY p.seq"
        ),
        {"a": first["seq"], "b": second["seq"]},
    ).all()
    # The answer's stalls are all its clips', not the target's alone (which said 0).
    assert [tuple(r) for r in stored] == [(first["seq"], 6), (second["seq"], len(second["clips"]))]

    write_export(db.session, tutor, tmp_path / "out")
    with open(tmp_path / "out" / "playback.csv", encoding="utf-8") as fh:
        assert next(csv.reader(fh)) == list(PLAYBACK_CLIP_COLUMNS)
    rows = _rows(tmp_path / "out" / "playback.csv")
    mine = [r for r in rows if r["seq"] == str(first["seq"])]
    assert [r["role"] for r in mine] == ["context"] * (len(first["clips"]) - 1) + ["target"]
    assert (mine[0]["stalls"], mine[0]["stalled_ms"]) == ("6", "1500")
    assert all(r["stalls"] == "0" for r in mine[1:])
    # The browser logs the media file; the export names the study's clip.
    assert mine[0]["clip"] not in ("", _file(first["clips"][0]["url"]))
    assert {r["seq"] for r in rows} == {str(first["seq"]), str(second["seq"])}
    assert len(rows) == len(first["clips"]) + len(second["clips"])
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text(encoding="utf-8"))
    assert {"name": "playback.csv", "rows": len(rows)}.items() <= next(
        f for f in manifest["files"] if f["name"] == "playback.csv"
    ).items()


def test_a_replayed_target_is_exported_once_per_play(tutor, participants, tmp_path):
    token = participants.started(tutor)
    item = participants.session(token)["items"][0]
    playback = _log(item, [0] * len(item["clips"]))
    replay = {**playback["clips"][-1], "play": 2, "stalls": 3, "played_to_end": False}
    playback["clips"].append(replay)
    reply = participants.answer(token, item["seq"], "sad", playback=playback, replays=1)
    assert reply.status_code == 201, reply.get_json()
    # The answer's stalls stay the first playing's; the replay's are in its own row.
    assert db.session.scalar(sa.text("SELECT stalls FROM answer")) == 0
    write_export(db.session, tutor, tmp_path / "out")
    rows = _rows(tmp_path / "out" / "playback.csv")
    targets = [(r["role"], r["play"], r["stalls"], r["played_to_end"]) for r in rows[-2:]]
    assert targets == [("target", "1", "0", "true"), ("target", "2", "3", "false")]
    assert rows[-1]["clip"] == rows[-2]["clip"]


def test_a_malformed_clip_entry_is_refused_and_nothing_stored(tutor, participants):
    token = participants.started(tutor)
    item = participants.session(token)["items"][0]
    playback = _log(item, [0] * len(item["clips"]))
    playback["clips"][-1]["stalled_ms"] = "a while"
    reply = participants.answer(token, item["seq"], "sad", playback=playback)
    assert reply.status_code == 422
    assert reply.get_json()["error"] == "invalid_answer"
    index = len(item["clips"]) - 1
    assert f"playback.clips[{index}].stalled_ms must be a number" in reply.get_json()["message"]
    assert db.session.scalar(sa.text("SELECT count(*) FROM answer")) == 0
