"""The facial animation parameters (MPEG-4 FAPs) the model predicts, their units and tracks.

Values are FAP units: a feature point's displacement from the neutral face divided by
``FAPU / 1024`` of the face it was measured on, so that a track measured on one face drives any
other face (ISO/IEC 14496-2). The names, order, signs and units are fixed by
``notes/SYNTHESIS-CONTRACT.md``; the renderer and the model both rely on them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FAP_NAMES: tuple[str, ...] = (
    "open_jaw",
    "lower_t_midlip",
    "raise_b_midlip",
    "stretch_l_cornerlip",
    "stretch_r_cornerlip",
    "raise_l_cornerlip",
    "raise_r_cornerlip",
    "push_b_lip",
    "push_t_lip",
    "raise_tongue_tip",
    "lift_l_cheek",
    "lift_r_cheek",
    "raise_l_i_eyebrow",
    "raise_r_i_eyebrow",
    "raise_l_o_eyebrow",
    "raise_r_o_eyebrow",
    "squeeze_l_eyebrow",
    "squeeze_r_eyebrow",
    "close_t_l_eyelid",
    "close_t_r_eyelid",
    "close_b_l_eyelid",
    "close_b_r_eyelid",
    "raise_nose",
)

FAPU_NAMES: tuple[str, ...] = ("MNS", "MW", "ENS", "ES", "IRISD")

FAPU_OF: dict[str, str] = {
    "open_jaw": "MNS",
    "lower_t_midlip": "MNS",
    "raise_b_midlip": "MNS",
    "stretch_l_cornerlip": "MW",
    "stretch_r_cornerlip": "MW",
    "raise_l_cornerlip": "MNS",
    "raise_r_cornerlip": "MNS",
    "push_b_lip": "MNS",
    "push_t_lip": "MNS",
    "raise_tongue_tip": "MNS",
    "lift_l_cheek": "ENS",
    "lift_r_cheek": "ENS",
    "raise_l_i_eyebrow": "ENS",
    "raise_r_i_eyebrow": "ENS",
    "raise_l_o_eyebrow": "ENS",
    "raise_r_o_eyebrow": "ENS",
    "squeeze_l_eyebrow": "ES",
    "squeeze_r_eyebrow": "ES",
    "close_t_l_eyelid": "IRISD",
    "close_t_r_eyelid": "IRISD",
    "close_b_l_eyelid": "IRISD",
    "close_b_r_eyelid": "IRISD",
    "raise_nose": "ENS",
}

# Facial markers cannot see the tongue, so this FAP is never measured from motion capture; the
# model takes it from a hand-set rule table instead of a trained one (see synthesis/README.md).
UNMEASURED_FAPS: tuple[str, ...] = ("raise_tongue_tip",)
MEASURED_FAPS: tuple[str, ...] = tuple(n for n in FAP_NAMES if n not in UNMEASURED_FAPS)

# Plausible speech ranges in FAP units (contract; Greta's editor ranges are wider), used by the
# simulator and by tests to express errors relative to a parameter's range.
FAP_RANGE: dict[str, tuple[float, float]] = {
    "open_jaw": (0.0, 500.0),
    **{n: (-400.0, 400.0) for n in FAP_NAMES if n != "open_jaw"},
}


@dataclass(frozen=True)
class Fapu:
    """The five face-size units of one face, as distances in that face's length unit (e.g. mm).

    The FAP unit is ``distance / 1024``; IRISD is the eyelid span of the open eye (upper to lower
    eyelid), which is what the eyelid FAPs are relative to.
    """

    MNS: float
    MW: float
    ENS: float
    ES: float
    IRISD: float

    def scale(self, names: tuple[str, ...] = FAP_NAMES) -> np.ndarray:
        """Return the length of one FAP unit for each named FAP (distance / 1024)."""
        return np.array([getattr(self, FAPU_OF[n]) / 1024.0 for n in names])


@dataclass(frozen=True)
class FapTracks:
    """FAP tracks sampled at a fixed frame rate: frame i is at time i / fps."""

    fps: float
    names: tuple[str, ...]
    values: np.ndarray
    emotion: str = "neutral"

    def __post_init__(self) -> None:
        values = np.asarray(self.values, dtype=float)
        if values.ndim != 2 or values.shape[1] != len(self.names):
            raise ValueError(
                f"values must have shape (n_frames, {len(self.names)}), got {values.shape}"
            )
        object.__setattr__(self, "values", values)

    @property
    def times(self) -> np.ndarray:
        """Return the time of each frame in seconds."""
        return np.arange(self.values.shape[0]) / self.fps

    @property
    def duration(self) -> float:
        """Return the time of the last frame in seconds (0 for a single frame)."""
        return (self.values.shape[0] - 1) / self.fps if self.values.shape[0] else 0.0

    def track(self, name: str) -> np.ndarray:
        """Return the values of one named FAP over time."""
        return self.values[:, self.names.index(name)]

    def select(self, names: tuple[str, ...]) -> FapTracks:
        """Return the tracks of the named FAPs only, in the given order."""
        columns = [self.names.index(n) for n in names]
        return FapTracks(self.fps, tuple(names), self.values[:, columns], self.emotion)


def lip_aperture(tracks: FapTracks) -> np.ndarray:
    """Return the inner-lip opening over time in MNS FAP units (0 = lips touching).

    The lower lip rides on the jaw (MPEG-4): its height is ``raise_b_midlip - open_jaw`` and the
    upper lip's is ``-lower_t_midlip``, relative to the neutral face, whose lips touch. A negative
    difference means the lips press together, which is an opening of 0.
    """
    gap = tracks.track("open_jaw") - tracks.track("lower_t_midlip") - tracks.track("raise_b_midlip")
    return np.maximum(gap, 0.0)
