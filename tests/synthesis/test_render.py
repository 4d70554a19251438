"""Audio through ffmpeg, and offline videos of the browser head (deterministic frames)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from synthesis.fap import FAP_NAMES, FapTracks
from synthesis.render import decode_audio, encode_audio, ffmpeg_exe, head_page, render_video
from synthesis.tracks import track_to_dict

pytestmark = pytest.mark.e2e

WIDTH, HEIGHT = 200, 240  # scale 0.5 of the head's 400 x 480


def _tone(seconds: float, rate: int = 22050) -> np.ndarray:
    t = np.arange(int(seconds * rate)) / rate
    return (8000 * np.sin(2 * np.pi * 220 * t)).astype(np.int16)


def _jaw_track() -> dict:
    """0.5 s at 60 fps: mouth closed for 0.2 s, then wide open."""
    values = np.zeros((31, len(FAP_NAMES)))
    values[12:, FAP_NAMES.index("open_jaw")] = 450
    return track_to_dict(FapTracks(fps=60.0, names=FAP_NAMES, values=values, emotion="neutral"))


def _frames(video: Path) -> np.ndarray:
    command = [
        ffmpeg_exe(),
        "-v",
        "error",
        "-i",
        str(video),
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "pipe:1",
    ]
    raw = subprocess.run(command, capture_output=True, check=True).stdout
    return np.frombuffer(raw, dtype=np.uint8).reshape(-1, HEIGHT, WIDTH, 3).astype(int)


def test_audio_round_trips_through_wav_and_m4a(tmp_path: Path) -> None:
    tone = _tone(0.5)
    wav = encode_audio(tone, 22050, tmp_path / "tone.wav")
    np.testing.assert_array_equal(decode_audio(wav), tone)
    m4a = decode_audio(encode_audio(tone, 22050, tmp_path / "tone.m4a"))
    assert abs(len(m4a) - len(tone)) < 0.03 * 22050
    with pytest.raises(ValueError, match="unsupported audio extension '.mp3'"):
        encode_audio(tone, 22050, tmp_path / "tone.mp3")


def test_video_frames_are_drawn_at_exact_times_and_repeat_exactly(tmp_path: Path) -> None:
    audio = encode_audio(_tone(0.5), 22050, tmp_path / "tone.m4a")
    track = _jaw_track()
    with head_page() as head:
        first = render_video(track, audio, tmp_path / "a.mp4", fps=10, scale=0.5, head=head)
        second = render_video(track, audio, tmp_path / "b.mp4", fps=10, scale=0.5, head=head)
        webm = render_video(track, None, tmp_path / "c.webm", fps=10, scale=0.5, head=head)
    frames = _frames(first)
    assert len(frames) == 6  # t = 0.0, 0.1, ..., 0.5
    np.testing.assert_array_equal(frames, _frames(second))
    # The mouth is shut at 0.0 and 0.1 s and open from 0.2 s: dark cavity pixels appear.
    mouth = frames[:, 140:180, 60:140]
    dark = (mouth.max(axis=3) < 90).sum(axis=(1, 2))
    assert dark[0] == dark[1] < 5
    assert np.all(dark[2:] > 60)
    assert len(decode_audio(first)) == pytest.approx(0.6 * 22050, rel=0.05)
    assert len(_frames(webm)) == 6


def test_unknown_video_extensions_are_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="use .mp4 or .webm"):
        render_video(_jaw_track(), None, tmp_path / "clip.gif")


def test_render_video_command_writes_the_file(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from synthesis.cli_tutor import render_video as command
    from synthesis.tracks import track_from_dict, write_track

    track = write_track(track_from_dict(_jaw_track()), tmp_path / "clip.track.json")
    audio = encode_audio(_tone(0.5), 22050, tmp_path / "clip.m4a")
    out = tmp_path / "clip.mp4"
    args = [str(track), str(audio), str(out), "--fps", "10", "--scale", "0.5"]
    result = CliRunner().invoke(command, args)
    assert result.exit_code == 0, result.output
    assert f"wrote {out}" in result.output
    assert len(_frames(out)) == 6
