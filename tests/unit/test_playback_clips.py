"""The per-clip playback log: checking ``playback.clips`` and flattening it into playback.csv."""

from __future__ import annotations

import pytest

from avlab_core.export_contract import PLAYBACK_CLIP_COLUMNS
from avlab_core.playback import (
    MAX_CLIPS,
    ClipInvalid,
    bounded_clips,
    checked_clip,
    checked_clips,
    clip_rows,
)

CONTEXT = {
    "file": "c1.webm",
    "role": "context",
    "onset_lag_ms": 20.04,
    "stalls": 6,
    "stalled_ms": 1500,
    "played_to_end": True,
    "error": None,
}
TARGET = {**CONTEXT, "file": "t1.webm", "role": "target", "stalls": 1, "stalled_ms": 80.0}


def test_entries_are_checked_and_their_stalls_totalled():
    clips, stalls = checked_clips({"clips": [CONTEXT, TARGET]})
    assert stalls == 7
    assert clips is not None
    assert [c["role"] for c in clips] == ["context", "target"]
    assert clips[0]["stalled_ms"] == 1500.0


def test_a_log_without_clips_has_none():
    assert checked_clips({"stalls": 2}) == (None, 0)


def test_missing_fields_take_their_defaults():
    assert checked_clip({"role": "a"}, "x") == {
        "file": None,
        "role": "a",
        "play": 1,
        "onset_lag_ms": None,
        "stalls": 0,
        "stalled_ms": None,
        "played_to_end": None,
        "error": None,
    }


@pytest.mark.parametrize(
    ("entry", "message"),
    [
        ("nope", "playback.clips[1] must be an object"),
        ({**TARGET, "role": "Target!"}, "playback.clips[1].role must be"),
        ({**TARGET, "role": None}, "playback.clips[1].role must be"),
        ({**TARGET, "stalls": -1}, "playback.clips[1].stalls must be a whole number"),
        ({**TARGET, "stalls": 1.5}, "playback.clips[1].stalls must be a whole number"),
        ({**TARGET, "stalls": True}, "playback.clips[1].stalls must be a whole number"),
        ({**TARGET, "stalled_ms": "long"}, "playback.clips[1].stalled_ms must be a number"),
        ({**TARGET, "stalled_ms": -5}, "playback.clips[1].stalled_ms must be between"),
        ({**TARGET, "onset_lag_ms": float("nan")}, "playback.clips[1].onset_lag_ms must be"),
        ({**TARGET, "played_to_end": "yes"}, "playback.clips[1].played_to_end must be true"),
        ({**TARGET, "error": 3}, "playback.clips[1].error must be text"),
        ({**TARGET, "file": ["a"]}, "playback.clips[1].file must be text"),
        ({**TARGET, "play": 0}, "playback.clips[1].play must be a whole number from 1"),
        ({**TARGET, "play": 2.0}, "playback.clips[1].play must be a whole number from 1"),
        ({**TARGET, "play": 1001}, "playback.clips[1].play must be a whole number from 1"),
    ],
)
def test_a_malformed_entry_is_refused_naming_its_field(entry, message):
    with pytest.raises(ClipInvalid, match=message.replace("[", r"\[").replace("]", r"\]")):
        checked_clips({"clips": [CONTEXT, entry]})


def test_clips_must_be_a_list():
    with pytest.raises(ClipInvalid, match="playback.clips must be a list"):
        checked_clips({"clips": {"role": "target"}})


def test_long_lists_are_bounded_and_long_texts_cut():
    many = [{"role": "context", "stalls": 1}] * (MAX_CLIPS + 5)
    clips, stalls = checked_clips({"clips": many})
    assert stalls == MAX_CLIPS + 5  # every entry counts, before the bound
    assert clips is not None
    kept = bounded_clips({"stalls": 3}, clips)
    assert len(kept["clips"]) == MAX_CLIPS
    assert kept["clips_truncated"] == MAX_CLIPS + 5
    assert bounded_clips({}, clips[:2]) == {"clips": clips[:2]}
    assert len(checked_clip({"role": "a", "error": "x" * 1000}, "e")["error"]) == 256


def test_rows_are_one_per_clip_in_playing_order():
    playback = {"clips": [CONTEXT, TARGET, {**TARGET, "file": "own.webm", "error": "boom"}]}
    rows = list(clip_rows("P0001", "main", "t3", 7, playback, {"c1.webm": "ba", "t1.webm": "da"}))
    assert [set(r) for r in rows] == [set(PLAYBACK_CLIP_COLUMNS)] * 3
    assert rows[0] == {
        "participant": "P0001",
        "block": "main",
        "trial": "t3",
        "seq": "7",
        "clip": "ba",
        "role": "context",
        "play": "1",
        "onset_lag_ms": "20",
        "stalls": "6",
        "stalled_ms": "1500",
        "played_to_end": "true",
        "error": "",
    }
    assert rows[1]["clip"] == "da"
    # A file the study does not know (a participant's own recording) is named as the file.
    assert (rows[2]["clip"], rows[2]["error"]) == ("own.webm", "boom")


def test_replays_are_rows_of_their_own_and_out_of_the_answers_stalls():
    replayed = {**TARGET, "play": 2, "stalls": 4, "played_to_end": False}
    clips, stalls = checked_clips({"clips": [CONTEXT, TARGET, replayed]})
    assert stalls == 7  # the first playing's (6 + 1): what an answer's stalls has meant
    rows = list(clip_rows("P0001", "main", "t3", 7, {"clips": clips}, {"t1.webm": "da"}))
    assert [(r["clip"], r["role"], r["play"], r["stalls"]) for r in rows[1:]] == [
        ("da", "target", "1", "1"),
        ("da", "target", "2", "4"),
    ]


def test_an_answer_without_clips_has_no_rows():
    assert list(clip_rows("P", "b", "t", 0, None, {})) == []
    assert list(clip_rows("P", "b", "t", 0, {"stalls": 1}, {})) == []
