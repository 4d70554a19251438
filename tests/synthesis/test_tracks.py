"""Track JSON round trip, blinks, and reading recorded alignments."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from synthesis.fap import FAP_NAMES, FapTracks
from synthesis.phones import Phone
from synthesis.tracks import (
    add_blinks,
    blink_profile,
    blink_times,
    read_alignment,
    read_track,
    track_from_dict,
    write_track,
)


def _tracks(n_frames: int = 121, fps: float = 60.0, emotion: str = "happy") -> FapTracks:
    rng = np.random.default_rng(3)
    values = rng.uniform(-300, 300, size=(n_frames, len(FAP_NAMES)))
    return FapTracks(fps=fps, names=FAP_NAMES, values=values, emotion=emotion)


def test_write_read_round_trip_rounds_to_integer_fap_units(tmp_path: Path) -> None:
    tracks = _tracks()
    path = write_track(tracks, tmp_path / "clip.track.json")
    data = json.loads(path.read_text())
    assert data["format"] == "avlab-fap-track"
    assert data["version"] == 1
    assert data["names"] == list(FAP_NAMES)
    assert data["duration_s"] == pytest.approx(2.0)
    assert all(isinstance(v, int) for v in data["frames"][0])
    back = read_track(path)
    assert back.fps == 60.0
    assert back.emotion == "happy"
    assert back.names == FAP_NAMES
    np.testing.assert_array_equal(back.values, np.rint(tracks.values))


def test_malformed_tracks_are_refused() -> None:
    good = {
        "format": "avlab-fap-track",
        "version": 1,
        "fps": 60,
        "emotion": "sad",
        "names": ["open_jaw"],
        "frames": [[1], [2]],
    }
    assert track_from_dict(good).values.shape == (2, 1)
    with pytest.raises(ValueError, match="not an avlab-fap-track"):
        track_from_dict({**good, "format": "fap"})
    with pytest.raises(ValueError, match="version 2"):
        track_from_dict({**good, "version": 2})
    with pytest.raises(ValueError, match="fps must be positive"):
        track_from_dict({**good, "fps": 0})


def test_blinks_shut_the_upper_lids_fully_and_are_reproducible() -> None:
    tracks = _tracks(n_frames=601)  # 10 s
    blinked = add_blinks(tracks, seed=7)
    onsets = blink_times(tracks.duration, seed=7)
    assert 2 <= len(onsets) <= 4
    assert np.all(np.diff(onsets) >= 2.5)
    lid = blinked.track("close_t_l_eyelid")
    peaks = [int(round((t + 0.085) * tracks.fps)) for t in onsets]
    assert np.allclose(lid[peaks], 1024.0, atol=1e-6)
    np.testing.assert_array_equal(add_blinks(tracks, seed=7).values, blinked.values)
    # Away from blinks, and on every other FAP, the track is untouched.
    quiet = blink_profile(tracks.times, onsets) == 0
    np.testing.assert_array_equal(lid[quiet], tracks.track("close_t_l_eyelid")[quiet])
    jaw = FAP_NAMES.index("open_jaw")
    np.testing.assert_array_equal(blinked.values[:, jaw], tracks.values[:, jaw])


def test_blink_profile_closes_fast_and_opens_slower() -> None:
    times = np.arange(0, 0.5, 0.005)
    closure = blink_profile(times, [0.1])
    assert closure[times < 0.1].max() == 0
    assert closure[int(round(0.2 / 0.005))] == pytest.approx(1.0)
    assert closure[times > 0.34].max() == 0
    rising = np.count_nonzero((closure > 0) & (times < 0.2))
    falling = np.count_nonzero((closure > 0) & (times > 0.2))
    assert falling > rising


def test_tracks_without_eyelids_come_back_unchanged() -> None:
    tracks = _tracks().select(("open_jaw", "raise_b_midlip"))
    assert add_blinks(tracks, seed=1) is tracks


def test_read_alignment_from_a_textgrid_and_json(tmp_path: Path) -> None:
    from praatio import textgrid

    grid = textgrid.Textgrid()
    words = textgrid.IntervalTier("words", [(0.1, 0.5, "bor")], 0.0, 0.6)
    phones = textgrid.IntervalTier(
        "phones", [(0.1, 0.2, "b"), (0.2, 0.4, "uː"), (0.4, 0.5, "r")], 0.0, 0.6
    )
    grid.addTier(words)
    grid.addTier(phones)
    path = tmp_path / "bor.TextGrid"
    grid.save(str(path), format="short_textgrid", includeBlankSpaces=True)
    read = read_alignment(path)
    assert [p.symbol for p in read] == ["_", "b", "uː", "r", "_"]
    assert read[-1].end == pytest.approx(0.6)
    assert [p.symbol for p in read_alignment(path, tier="words")] == ["_", "bor", "_"]

    as_json = tmp_path / "bor.json"
    as_json.write_text(json.dumps([{"symbol": "b", "start": 0, "end": 0.1}]))
    assert read_alignment(as_json) == [Phone("b", 0.0, 0.1)]
    as_json.write_text(
        json.dumps(
            [{"symbol": "b", "start": 0, "end": 0.2}, {"symbol": "a", "start": 0.1, "end": 0.3}]
        )
    )
    with pytest.raises(ValueError, match="overlaps"):
        read_alignment(as_json)
    with pytest.raises(ValueError, match="no interval tier 'syllables'"):
        read_alignment(path, tier="syllables")


def _recording(tmp_path: Path, seconds: float) -> Path:
    from synthesis.render import encode_audio

    tone = (4000 * np.sin(np.arange(int(seconds * 22050)) * 0.05)).astype(np.int16)
    return encode_audio(tone, 22050, tmp_path / "take.wav")


def test_load_recording_fits_the_alignment_to_the_audio(tmp_path: Path) -> None:
    from synthesis.tracks import load_recording

    audio = _recording(tmp_path, 0.8)
    alignment = tmp_path / "take.json"
    alignment.write_text(
        json.dumps(
            [{"symbol": "m", "start": 0.1, "end": 0.3}, {"symbol": "a", "start": 0.3, "end": 0.6}]
        )
    )
    utterance = load_recording(audio, alignment)
    assert [(p.symbol, p.start, p.end) for p in utterance.phones] == [
        ("_", 0.0, 0.1),
        ("m", 0.1, 0.3),
        ("a", 0.3, 0.6),
        ("_", 0.6, pytest.approx(0.8)),
    ]
    assert utterance.duration == pytest.approx(0.8)
    alignment.write_text(json.dumps([{"symbol": "a", "start": 0.0, "end": 1.2}]))
    with pytest.raises(ValueError, match="after the audio"):
        load_recording(audio, alignment)


def test_make_head_clip_from_text_and_from_a_recording(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from synthesis.cli_tutor import make_head_clip

    runner = CliRunner()
    result = runner.invoke(
        make_head_clip, [str(tmp_path / "hej"), "--text", "Hej då!", "--emotion", "happy"]
    )
    assert result.exit_code == 0, result.output
    track = read_track(tmp_path / "hej.track.json")
    assert track.emotion == "happy" and (tmp_path / "hej.m4a").is_file()

    audio = _recording(tmp_path, 0.5)
    alignment = tmp_path / "take.json"
    alignment.write_text(
        json.dumps(
            [{"symbol": "m", "start": 0.0, "end": 0.2}, {"symbol": "a", "start": 0.2, "end": 0.5}]
        )
    )
    args = [str(tmp_path / "take"), "--recording", str(audio), "--alignment", str(alignment)]
    result = runner.invoke(make_head_clip, args)
    assert result.exit_code == 0, result.output
    assert read_track(tmp_path / "take.track.json").duration == pytest.approx(0.5, abs=0.02)

    result = runner.invoke(make_head_clip, [str(tmp_path / "x"), "--recording", str(audio)])
    assert result.exit_code != 0 and "needs --alignment" in result.output
