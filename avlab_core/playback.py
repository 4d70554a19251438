"""Per-clip playback logs: checking the entries an answer brings, and flattening them into
playback.csv rows.

Free of Flask and SQL: the answer path validates with ``checked_clips`` and the export
flattens with ``clip_rows``, and both are unit-tested on plain dicts.

An entry of ``playback.clips`` (the browser's ``newClipEntry``) is one clip a trial played,
in the order it played: ``file`` (the media file's public name), ``role`` (``context``,
``target``, a pairwise side ``a``/``b``, a discrimination interval ``a``/``b``/``x``/``1``...),
``play`` (1 for the trial's first playing, 2, 3... for the replays the participant asked
for), ``onset_lag_ms``, ``stalls``, ``stalled_ms``, ``played_to_end`` and ``error``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator, Mapping
from typing import Any

# What an answer's log keeps of its clips: a trial plays a handful, so more is a broken
# client; the first ones are kept and the number dropped noted (as ``events_truncated``).
MAX_CLIPS = 100
ROLE_PATTERN = re.compile(r"^[a-z0-9_]{1,16}$")
MAX_TEXT = 256
MAX_MS = 24 * 3600 * 1000
MAX_PLAY = 1000  # a trial replayed more often is a broken client


class ClipInvalid(ValueError):
    """A malformed ``playback.clips`` entry; the message names the field."""


def _ms(entry: Mapping[str, Any], field: str, where: str, *, low: float) -> float | None:
    value = entry.get(field)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ClipInvalid(f"{where}.{field} must be a number")
    if not low <= value <= MAX_MS:
        raise ClipInvalid(f"{where}.{field} must be between {low:g} and {MAX_MS:g}")
    return float(value)


def _text(entry: Mapping[str, Any], field: str, where: str) -> str | None:
    value = entry.get(field)
    if value is not None and not isinstance(value, str):
        raise ClipInvalid(f"{where}.{field} must be text")
    return value[:MAX_TEXT] if value else None


def checked_clip(entry: Any, where: str) -> dict[str, Any]:
    """Return one entry with its fields checked and normalised; raise ``ClipInvalid``."""
    if not isinstance(entry, dict):
        raise ClipInvalid(f"{where} must be an object")
    role = entry.get("role")
    if not isinstance(role, str) or not ROLE_PATTERN.match(role):
        raise ClipInvalid(f"{where}.role must be 1 to 16 lower-case letters, digits or '_'")
    stalls = entry.get("stalls", 0)
    if isinstance(stalls, bool) or not isinstance(stalls, int) or not 0 <= stalls <= 10**6:
        raise ClipInvalid(f"{where}.stalls must be a whole number from 0 to 1000000")
    play = entry.get("play", 1)  # entries from runners before replays were logged: the first
    if isinstance(play, bool) or not isinstance(play, int) or not 1 <= play <= MAX_PLAY:
        raise ClipInvalid(f"{where}.play must be a whole number from 1 to {MAX_PLAY}")
    played = entry.get("played_to_end")
    if played is not None and not isinstance(played, bool):
        raise ClipInvalid(f"{where}.played_to_end must be true or false")
    return {
        "file": _text(entry, "file", where),
        "role": role,
        "play": play,
        "onset_lag_ms": _ms(entry, "onset_lag_ms", where, low=-1e5),
        "stalls": stalls,
        "stalled_ms": _ms(entry, "stalled_ms", where, low=0),
        "played_to_end": played,
        "error": _text(entry, "error", where),
    }


def checked_clips(playback: Mapping[str, Any]) -> tuple[list[dict[str, Any]] | None, int]:
    """Return the log's checked clip entries (None: the log has none) and the total stalls of
    the trial's first playing (every clip of it; replays' stalls are in their own entries).

    Every entry is checked, and the total counts every first-playing entry, before the list
    is bounded to ``MAX_CLIPS`` by ``bounded_clips``.
    """
    clips = playback.get("clips")
    if clips is None:
        return None, 0
    if not isinstance(clips, list):
        raise ClipInvalid("playback.clips must be a list")
    checked = [checked_clip(e, f"playback.clips[{i}]") for i, e in enumerate(clips)]
    return checked, sum(c["stalls"] for c in checked if c["play"] == 1)


def bounded_clips(playback: dict[str, Any], clips: list[dict[str, Any]]) -> dict[str, Any]:
    """Return the log with its checked clips, the first ``MAX_CLIPS`` of them."""
    if len(clips) <= MAX_CLIPS:
        return {**playback, "clips": clips}
    return {**playback, "clips": clips[:MAX_CLIPS], "clips_truncated": len(clips)}


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{round(value, 1):g}"
    return str(value)


def clip_rows(
    participant: str,
    block: str,
    trial: str,
    seq: int,
    playback: Mapping[str, Any] | None,
    clip_ids: Mapping[str, str],
) -> Iterator[dict[str, str]]:
    """Yield an answer's playback.csv rows by column name, one per clip it played, in order.

    ``clip_ids`` maps a media file's public name to the study's clip id (the browser only
    knows the file, so that a clip's id cannot tell the answer); a file not in it (a
    participant's own recording) is written as its file name.
    """
    for entry in (playback or {}).get("clips") or ():
        file = entry.get("file") or ""
        yield {
            "participant": participant,
            "block": block,
            "trial": trial,
            "seq": str(seq),
            "clip": clip_ids.get(file, file),
            "role": entry.get("role") or "",
            "play": str(entry.get("play") or 1),
            **{
                field: _cell(entry.get(field))
                for field in ("onset_lag_ms", "stalls", "stalled_ms", "played_to_end", "error")
            },
        }
