"""Hand-set articulation per viseme: targets in FAP units and one dominance function each.

This is phonetic knowledge written down, not measured: the corpus simulator builds its known
ground truth from it, and the trained models take their tongue track from it (facial markers
cannot see the tongue). Values are for a neutral face at normal effort; ``synthesis.expressions``
scales and offsets them per emotion.

Targets: jaw opening ~300 FAP units for /a/ (about 9 mm on a face with MNS 30 mm), lip
compression at /p b m/ (upper and lower lip past the closing point, so that averaging with the
neighbours still closes the lips), protrusion with narrower lips for rounded vowels and /ɧ ɕ/.
Dominance: very high and fast for /p b m/ and /f v/ (the closure must be reached), low for /h/
(transparent) and /k g ŋ/ (lips free), so that rounding spreads across them (anticipatory
coarticulation, Cohen & Massaro 1993).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synthesis.fap import FAP_NAMES
from synthesis.visemes import VISEMES

# The FAPs of the jaw, lips and tongue: the first ten of FAP_NAMES.
ARTICULATORY_FAPS: tuple[str, ...] = FAP_NAMES[: FAP_NAMES.index("raise_tongue_tip") + 1]

# jaw, upper lip down, lower lip up, stretch (both corners), corner raise (both), push lower,
# push upper, tongue tip up.
_TARGETS: dict[str, tuple[float, ...]] = {
    "sil": (20, 0, 0, 0, 0, 0, 0, 0),
    "PP": (40, 60, 80, 0, 0, 20, 20, 0),
    "FF": (60, -20, 120, -10, 0, -40, 10, 0),
    "DD": (90, 0, 0, 0, 0, 0, 0, 400),
    "LL": (130, 0, 0, 10, 0, 0, 0, 350),
    "SS": (50, -10, 10, 40, 0, 0, 0, 250),
    "RR": (110, 0, 0, 0, 0, 30, 30, 200),
    "RX": (80, 0, 0, -20, 0, 40, 40, 300),
    "SJ": (70, 0, 0, -120, 0, 180, 200, 50),
    "TJ": (60, -10, 10, -60, 0, 120, 130, 150),
    "KK": (100, 0, 0, 0, 0, 0, 0, -50),
    "JJ": (60, 0, 0, 100, 0, 0, 0, 100),
    "HH": (150, 0, 0, 0, 0, 0, 0, 0),
    "ii": (80, 0, 0, 160, 10, -20, -20, 100),
    "ih": (110, 0, 0, 120, 5, -10, -10, 80),
    "ee": (150, 0, 0, 130, 5, -10, -10, 60),
    "ae": (230, 0, 0, 100, 0, 0, 0, 20),
    "yy": (80, 0, 0, -140, 0, 220, 230, 80),
    "oe": (150, 0, 0, -100, 0, 170, 180, 30),
    "uu": (90, 0, 0, -170, 0, 250, 260, 0),
    "uh": (80, 20, 20, -120, 0, 60, 60, 30),
    "oo": (200, 0, 0, -110, 0, 170, 180, 0),
    "aa": (330, 0, 0, -20, 0, 40, 40, 0),
    "a": (300, 0, 0, 30, 0, 0, 0, 10),
    "schwa": (120, 0, 0, 20, 0, 0, 0, 20),
}

# alpha, theta (anticipatory rate, 1/s**c), phi (carry-over rate), c.
_DOMINANCE: dict[str, tuple[float, float, float, float]] = {
    "sil": (0.6, 8.0, 8.0, 1.0),
    "PP": (12.0, 30.0, 35.0, 1.0),
    "FF": (6.0, 25.0, 28.0, 1.0),
    "DD": (1.2, 20.0, 22.0, 1.0),
    "LL": (1.0, 18.0, 20.0, 1.0),
    "SS": (2.0, 22.0, 24.0, 1.0),
    "RR": (0.8, 18.0, 18.0, 1.0),
    "RX": (1.2, 20.0, 20.0, 1.0),
    "SJ": (2.5, 15.0, 18.0, 1.2),
    "TJ": (2.0, 17.0, 18.0, 1.2),
    "KK": (0.5, 18.0, 20.0, 1.0),
    "JJ": (1.0, 18.0, 18.0, 1.0),
    "HH": (0.1, 12.0, 12.0, 1.0),
    "ii": (2.0, 13.0, 14.0, 1.2),
    "ih": (1.5, 15.0, 16.0, 1.1),
    "ee": (1.8, 13.0, 14.0, 1.2),
    "ae": (1.8, 13.0, 14.0, 1.2),
    "yy": (2.2, 12.0, 14.0, 1.2),
    "oe": (2.0, 12.0, 14.0, 1.2),
    "uu": (2.5, 11.0, 13.0, 1.2),
    "uh": (2.2, 12.0, 14.0, 1.2),
    "oo": (2.0, 12.0, 14.0, 1.2),
    "aa": (2.0, 12.0, 13.0, 1.3),
    "a": (1.8, 13.0, 14.0, 1.2),
    "schwa": (0.7, 16.0, 16.0, 1.0),
}

# Compression of the lips at closure in FAP units: the lower lip's target is set so that the
# aperture reaches minus this, whatever jaw the emotion adds (see expressions.emotion_targets).
CLOSURE_MARGIN: dict[str, float] = {"PP": 100.0, "FF": 40.0}


@dataclass(frozen=True)
class VisemeParameters:
    """One Cohen-Massaro parameter set per viseme class and modelled parameter, each (V, P)."""

    target: np.ndarray
    alpha: np.ndarray
    theta: np.ndarray
    phi: np.ndarray
    shape: np.ndarray

    def take(self, columns: list[int] | slice) -> VisemeParameters:
        """Return the parameter sets of some modelled parameters only."""
        return VisemeParameters(
            *(getattr(self, f)[:, columns] for f in ("target", "alpha", "theta", "phi", "shape"))
        )

    @staticmethod
    def concat(parts: list[VisemeParameters]) -> VisemeParameters:
        """Return the parameter sets of several groups side by side (along parameters)."""
        fields = ("target", "alpha", "theta", "phi", "shape")
        return VisemeParameters(
            *(np.concatenate([getattr(p, f) for p in parts], axis=1) for f in fields)
        )


def articulatory_targets() -> np.ndarray:
    """Return the neutral targets (V, len(ARTICULATORY_FAPS)) in VISEMES order."""
    rows = []
    for viseme in VISEMES:
        jaw, lt, rb, stretch, corner, push_b, push_t, tongue = _TARGETS[viseme]
        rows.append((jaw, lt, rb, stretch, stretch, corner, corner, push_b, push_t, tongue))
    return np.array(rows, dtype=float)


def dominance_table() -> np.ndarray:
    """Return (V, 4) columns alpha, theta, phi, c in VISEMES order."""
    return np.array([_DOMINANCE[v] for v in VISEMES], dtype=float)


def viseme_parameters(targets: np.ndarray, rate_scale: float = 1.0) -> VisemeParameters:
    """Return parameter sets with the given targets (V, P) and the hand-set dominances.

    Every parameter of a viseme shares that viseme's dominance function; ``rate_scale``
    multiplies both rates (faster articulation for, e.g., angry speech).
    """
    table = dominance_table()
    n_params = targets.shape[1]

    def column(i: int) -> np.ndarray:
        return np.repeat(table[:, i : i + 1], n_params, axis=1)

    return VisemeParameters(
        target=np.asarray(targets, dtype=float),
        alpha=column(0),
        theta=column(1) * rate_scale,
        phi=column(2) * rate_scale,
        shape=column(3),
    )


def tongue_rules() -> VisemeParameters:
    """Return the hand-set model of raise_tongue_tip (one parameter), the same in every emotion."""
    tongue = articulatory_targets()[:, [ARTICULATORY_FAPS.index("raise_tongue_tip")]]
    return viseme_parameters(tongue)
