"""Lip closures held over their acoustic constrictions, and the audio-visual offsets they give.

A face track (any model's) is made to agree with the audio at every labial token: for /p b m/
the lips are sealed from the acoustic closure onset to the burst and parted on the first frame
after it; for /f v/ the lower lip is at the upper teeth over the frication. Just before the
onset the lips are kept apart, so that the visible closure starts with the audible one.

``av_offsets`` measures a track against the landmarks, as a reviewer would: when do the lips
close and open, in ms relative to the closure onset and the burst. Offsets follow ITU-R
BT.1359's sign: positive when the sound comes first (the picture lags), negative when the
picture leads. BT.1359 puts the threshold of detectability at +45 ms / -125 ms and of
acceptability at +90 ms / -185 ms (van Wassenhove et al. 2007 find a similar window for
speech).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from synthesis.acoustics import LIP_VISEMES, Constriction
from synthesis.fap import FapTracks

# ITU-R BT.1359-1 (1998), in ms: sound before picture is positive.
ITU_DETECTABLE = (-125.0, 45.0)
ITU_ACCEPTABLE = (-185.0, 90.0)

# Lip gap (open_jaw - lower_t_midlip - raise_b_midlip, MNS units; 0 = lips touch) that counts
# as sealed for /p b m/ and as lower lip at the upper teeth for /f v/ (60 units is about 2.7 px
# on the browser head, the height of the upper teeth's edge below the closed lips).
SEALED_GAP = {"PP": 0.0, "FF": 60.0}
_PRESS = {"PP": -20.0, "FF": 20.0}  # what is drawn during the constriction
_APART = {"PP": 8.0, "FF": 72.0}  # just before the onset: not yet closed
_OPEN = {"PP": 30.0, "FF": 90.0}  # first frame after the release: visibly open
_RAMP_S = 0.03


@dataclass(frozen=True)
class AvOffset:
    """One labial token measured on a track: landmarks, visible events, offsets (ms)."""

    index: int
    symbol: str
    viseme: str
    onset: float
    release: float
    after_pause: bool
    from_audio: bool
    closed_at: float | None
    opened_at: float | None

    @property
    def closure_offset_ms(self) -> float | None:
        """Return visible closure minus closure onset, ms (positive: the picture lags)."""
        return None if self.closed_at is None else 1000.0 * (self.closed_at - self.onset)

    @property
    def release_offset_ms(self) -> float | None:
        """Return visible opening minus the burst, ms (positive: the picture lags)."""
        return None if self.opened_at is None else 1000.0 * (self.opened_at - self.release)

    def within(self, limits: tuple[float, float] = ITU_DETECTABLE) -> bool:
        """Return True when both offsets lie inside ``limits`` (ms, BT.1359 sign)."""
        offsets = (self.closure_offset_ms, self.release_offset_ms)
        return all(o is not None and limits[0] <= o <= limits[1] for o in offsets)


def lip_gap(tracks: FapTracks) -> np.ndarray:
    """Return the signed inner-lip gap per frame in MNS units (negative = lips pressed)."""
    return (
        tracks.track("open_jaw") - tracks.track("lower_t_midlip") - tracks.track("raise_b_midlip")
    )


def enforce_closures(tracks: FapTracks, constrictions: Sequence[Constriction]) -> FapTracks:
    """Return the track with every labial token closed over its constriction (see module)."""
    names = list(tracks.names)
    values = np.array(tracks.values, dtype=float)
    times = tracks.times
    upper, lower = names.index("lower_t_midlip"), names.index("raise_b_midlip")
    jaw = names.index("open_jaw")
    labials = [c for c in constrictions if c.viseme in LIP_VISEMES]
    # Events go to the nearest frame (half a frame early at most), not the next one.
    half = 0.5 / tracks.fps
    held = np.zeros(len(times), dtype=bool)
    for c in labials:
        held |= (times >= c.onset - half) & (times < c.release - half)
    for c in labials:
        gap = values[:, jaw] - values[:, upper] - values[:, lower]
        target = gap.copy()
        onset, release = c.onset - half, c.release - half
        during = (times >= onset) & (times < release)
        before = (times >= onset - _RAMP_S) & (times < onset) & ~held
        after = (times >= release) & (times < release + _RAMP_S)
        target[during] = np.minimum(gap[during], _PRESS[c.viseme])
        target[before] = np.maximum(gap[before], _APART[c.viseme])
        # Opening: at least _OPEN on the first frame after the burst, fading into the model.
        fade = 1.0 - (times[after] - release) / _RAMP_S
        target[after] = np.maximum(gap[after], _OPEN[c.viseme] * np.clip(fade * 2, 0, 1))
        change = target - gap  # split between the lips: each moves half
        values[:, upper] -= change / 2
        values[:, lower] -= change / 2
    return FapTracks(fps=tracks.fps, names=tracks.names, values=values, emotion=tracks.emotion)


def av_offsets(tracks: FapTracks, constrictions: Sequence[Constriction]) -> list[AvOffset]:
    """Measure when the track's lips close and open at each labial token."""
    gap = np.rint(lip_gap(tracks))  # as stored: integer FAP units
    times = tracks.times
    rows = []
    for c in constrictions:
        if c.viseme not in LIP_VISEMES:
            continue
        closed = gap <= SEALED_GAP[c.viseme]
        inside = np.flatnonzero((times >= c.onset - 0.15) & (times <= c.release) & closed)
        closed_at = opened_at = None
        if len(inside):
            # The closed run that reaches furthest towards the burst.
            last = int(inside[-1])
            first = last
            while first > 0 and closed[first - 1]:
                first -= 1
            closed_at = float(times[first])
            end = last
            while end + 1 < len(closed) and closed[end + 1]:
                end += 1
            opened_at = float(times[end + 1]) if end + 1 < len(times) else None
        rows.append(
            AvOffset(
                c.index,
                c.symbol,
                c.viseme,
                c.onset,
                c.release,
                c.after_pause,
                c.from_audio,
                closed_at,
                opened_at,
            )
        )
    return rows
