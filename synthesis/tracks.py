"""Facial-animation tracks for speech: generate them, add blinks, store them as JSON.

A track is a ``synthesis.fap.FapTracks``: MPEG-4 FAP values (FAP units) sampled at ``fps``.
On disk it is the ``avlab-fap-track`` JSON the browser head (``static/js/talking_head.js``)
reads, with frames rounded to integers as in MPEG-4 ``.fap`` files.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from synthesis.espeak import Utterance
from synthesis.fap import FapTracks
from synthesis.phones import Phone
from synthesis.render import decode_audio

TRACK_FORMAT = "avlab-fap-track"
TRACK_VERSION = 1

# Upper-lid FAPs driven by blinks, and the value at which MPEG-4 says the lid is shut.
_UPPER_LIDS = ("close_t_l_eyelid", "close_t_r_eyelid")
_LOWER_LIDS = ("close_b_l_eyelid", "close_b_r_eyelid")
_LID_SHUT = 1024.0


def track_to_dict(tracks: FapTracks) -> dict[str, Any]:
    """Return the ``avlab-fap-track`` JSON object for a track (frames as integer FAP units)."""
    frames = np.rint(np.asarray(tracks.values, dtype=float)).astype(int)
    return {
        "format": TRACK_FORMAT,
        "version": TRACK_VERSION,
        "fps": float(tracks.fps),
        "duration_s": round(float(tracks.duration), 6),
        "emotion": tracks.emotion,
        "names": list(tracks.names),
        "frames": frames.tolist(),
    }


def track_from_dict(data: dict[str, Any]) -> FapTracks:
    """Build a FapTracks from an ``avlab-fap-track`` JSON object; raise ValueError if malformed."""
    if data.get("format") != TRACK_FORMAT:
        raise ValueError(f"not an {TRACK_FORMAT} document (format={data.get('format')!r})")
    if data.get("version") != TRACK_VERSION:
        raise ValueError(f"unsupported {TRACK_FORMAT} version {data.get('version')!r}")
    names = tuple(data["names"])
    values = np.asarray(data["frames"], dtype=float).reshape(-1, len(names))
    fps = float(data["fps"])
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    return FapTracks(fps=fps, names=names, values=values, emotion=str(data["emotion"]))


def write_track(tracks: FapTracks, path: str | Path) -> Path:
    """Write a track as ``avlab-fap-track`` JSON and return the path."""
    path = Path(path)
    path.write_text(json.dumps(track_to_dict(tracks), separators=(",", ":")), encoding="utf-8")
    return path


def read_track(path: str | Path) -> FapTracks:
    """Read an ``avlab-fap-track`` JSON file."""
    return track_from_dict(json.loads(Path(path).read_text(encoding="utf-8")))


def blink_times(duration: float, *, seed: int) -> np.ndarray:
    """Draw blink onsets for a clip: first within 0.3-1.2 s, then every 2.5-5 s."""
    rng = np.random.default_rng(seed)
    onsets = []
    t = rng.uniform(0.3, 1.2)
    while t < duration - 0.25:
        onsets.append(t)
        t += rng.uniform(2.5, 5.0)
    return np.asarray(onsets)


def blink_profile(times: np.ndarray, onsets: Sequence[float]) -> np.ndarray:
    """Return lid closure 0..1 over ``times``: shut in 70 ms, held 30 ms, open in 130 ms."""
    closure = np.zeros_like(times, dtype=float)
    for onset in onsets:
        dt = times - onset
        closing = np.clip(dt / 0.07, 0.0, 1.0)
        opening = np.clip(1.0 - (dt - 0.10) / 0.13, 0.0, 1.0)
        shape = np.where(dt < 0.10, closing, opening) * (dt >= 0)
        closure = np.maximum(closure, shape)
    return closure


def add_blinks(tracks: FapTracks, *, seed: int = 0) -> FapTracks:
    """Return the track with blinks on both upper lids (and a slight lift of the lower ones).

    The blink closes each lid from wherever the emotion holds it, so a frowning or sleepy lid
    still shuts fully at the blink's peak. Tracks without eyelid FAPs come back unchanged.
    """
    names = list(tracks.names)
    if not all(name in names for name in _UPPER_LIDS):
        return tracks
    closure = blink_profile(tracks.times, blink_times(tracks.duration, seed=seed))
    values = np.array(tracks.values, dtype=float)
    for name in _UPPER_LIDS:
        column = names.index(name)
        values[:, column] += (_LID_SHUT - values[:, column]) * closure
    for name in _LOWER_LIDS:
        if name in names:
            values[:, names.index(name)] += 80.0 * closure
    return FapTracks(fps=tracks.fps, names=tracks.names, values=values, emotion=tracks.emotion)


def speech_track(
    phones: Sequence[Phone],
    *,
    emotion: str,
    duration: float | None = None,
    fps: float = 60.0,
    seed: int = 0,
) -> FapTracks:
    """Predict the face for aligned phones with the shipped model of ``emotion``, with blinks."""
    from synthesis.model import load_shipped

    model = load_shipped(emotion)
    tracks = model.predict(phones, fps=fps, duration=duration)
    return add_blinks(tracks, seed=seed)


def read_alignment(path: str | Path, *, tier: str | None = None) -> list[Phone]:
    """Read a phone alignment for a recording: a Praat TextGrid or a JSON list.

    A TextGrid uses the interval tier ``tier`` (default: one named "phones", "phone" or
    "segments", else the last interval tier); empty intervals become "_" (silence). JSON is
    ``[{"symbol": "l", "start": 0.12, "end": 0.18}, ...]``.
    """
    path = Path(path)
    if path.suffix.lower() == ".json":
        items = json.loads(path.read_text(encoding="utf-8"))
        phones = [Phone(str(i["symbol"]), float(i["start"]), float(i["end"])) for i in items]
    else:
        phones = _textgrid_phones(path, tier)
    _check_alignment(phones, path)
    return phones


def load_recording(
    audio: str | Path, alignment: str | Path, *, tier: str | None = None, sample_rate: int = 22050
) -> Utterance:
    """Read a recording and its phone alignment as an Utterance, like one from ``speak``.

    The alignment must fit the audio (ending at most 50 ms after it); a gap after its last
    phone becomes silence ("_"), so the phones again end exactly at the audio's end.
    """
    samples = decode_audio(audio, sample_rate=sample_rate)
    duration = len(samples) / sample_rate
    phones = read_alignment(alignment, tier=tier)
    if phones[-1].end > duration + 0.05:
        raise ValueError(
            f"{alignment}: the alignment ends at {phones[-1].end:.3f} s, after the audio "
            f"({duration:.3f} s)"
        )
    phones = [p for p in phones if p.start < duration]
    last = phones[-1]
    if last.end >= duration - 1e-3:
        phones[-1] = Phone(last.symbol, last.start, duration)
    else:
        phones.append(Phone("_", last.end, duration))
    if phones[0].start > 0:
        phones.insert(0, Phone("_", 0.0, phones[0].start))
    return Utterance(samples=samples, sample_rate=sample_rate, phones=phones, voice="recording")


def _textgrid_phones(path: Path, tier: str | None) -> list[Phone]:
    from praatio import textgrid

    grid = textgrid.openTextgrid(str(path), includeEmptyIntervals=True)
    names = [
        name for name in grid.tierNames if isinstance(grid.getTier(name), textgrid.IntervalTier)
    ]
    if not names:
        raise ValueError(f"{path}: no interval tier")
    if tier is None:
        preferred = [n for n in names if n.lower() in ("phones", "phone", "segments")]
        tier = preferred[0] if preferred else names[-1]
    if tier not in names:
        raise ValueError(f"{path}: no interval tier {tier!r} (tiers: {', '.join(names)})")
    return [
        Phone(entry.label.strip() or "_", float(entry.start), float(entry.end))
        for entry in grid.getTier(tier).entries
    ]


def _check_alignment(phones: Sequence[Phone], source: Path) -> None:
    if not phones:
        raise ValueError(f"{source}: the alignment has no phones")
    for before, after in zip(phones, phones[1:], strict=False):
        if after.start < before.end - 1e-6:
            raise ValueError(f"{source}: {after.symbol!r} at {after.start}s overlaps {before}")
    for phone in phones:
        if phone.end <= phone.start:
            raise ValueError(f"{source}: {phone} has no duration")
