"""Emotional expression in FAP terms: FACS action units -> FAP offsets, and emotional articulation.

The simulator's ground truth for an emotion is the neutral articulation of
``synthesis.articulation``, scaled per emotion (sad speech has a smaller jaw, angry speech
faster, larger movements), plus a constant expression built from the action units the
literature gives for that emotion (Ekman & Friesen's FACS prototypes):

- happy AU6 (cheek raiser) + AU12 (lip corner puller);
- sad AU1 (inner brow raiser) + AU4 (brow lowerer) + AU15 (lip corner depressor);
- angry AU4 + AU5 (upper lid raiser) + AU7 (lid tightener) + AU23 (lip tightener);
- surprise AU1 + AU2 (outer brow raiser) + AU5 + AU26 (jaw drop);
- fear AU1 + AU2 + AU4 + AU5 + AU20 (lip stretcher) + AU26;
- disgust AU9 (nose wrinkler) + AU15 + AU16 (lower lip depressor).

Action units are summed at intensity 1 unless ``AU_INTENSITY`` says otherwise: sad raises
the inner brows strongly with only a slight brow lowerer, so its brows slant up towards the
middle (net inner raise about 200 units, outer ends not raised) instead of frowning.

Happy keeps its upper-lip raise small (``HAPPY_UPPER_LIP_RAISE``): a smile that lifts the upper
lip shows the gums, which the paper's participants disliked.
"""

from __future__ import annotations

import numpy as np

from synthesis.articulation import (
    ARTICULATORY_FAPS,
    CLOSURE_MARGIN,
    VisemeParameters,
    articulatory_targets,
    viseme_parameters,
)
from synthesis.fap import FAP_NAMES
from synthesis.visemes import VISEMES

EMOTIONS: tuple[str, ...] = ("neutral", "happy", "sad", "angry", "surprise", "fear", "disgust")

# Upper-lip raise (-lower_t_midlip) that starts to show the gums, in MNS FAP units: about 3 mm
# on a face with MNS 30 mm. Happy faces must stay below it on every frame.
GUM_SHOW_UPPER_LIP_RAISE = 100.0
HAPPY_UPPER_LIP_RAISE = 30.0


def _both(name: str, value: float) -> dict[str, float]:
    """Return the left and right FAP of a symmetric pair, e.g. 'lift_{}_cheek'."""
    return {name.format("l"): value, name.format("r"): value}


# Each action unit as FAP offsets (FAP units, from the neutral face).
ACTION_UNITS: dict[int, dict[str, float]] = {
    1: {**_both("raise_{}_i_eyebrow", 170.0)},
    2: {**_both("raise_{}_o_eyebrow", 200.0)},
    4: {
        **_both("squeeze_{}_eyebrow", 150.0),
        **_both("raise_{}_i_eyebrow", -110.0),
        **_both("raise_{}_o_eyebrow", -50.0),
    },
    5: {**_both("close_t_{}_eyelid", -200.0)},
    6: {**_both("lift_{}_cheek", 240.0), **_both("close_b_{}_eyelid", 180.0)},
    7: {**_both("close_b_{}_eyelid", 180.0), **_both("close_t_{}_eyelid", 60.0)},
    9: {"raise_nose": 300.0, **_both("raise_{}_i_eyebrow", -60.0), "lower_t_midlip": -40.0},
    12: {
        **_both("raise_{}_cornerlip", 300.0),
        **_both("stretch_{}_cornerlip", 150.0),
        "lower_t_midlip": -HAPPY_UPPER_LIP_RAISE,
    },
    15: {**_both("raise_{}_cornerlip", -160.0)},
    16: {"raise_b_midlip": -120.0},
    20: {**_both("stretch_{}_cornerlip", 150.0), **_both("raise_{}_cornerlip", -40.0)},
    23: {
        **_both("stretch_{}_cornerlip", -80.0),
        "lower_t_midlip": 30.0,
        "raise_b_midlip": 30.0,
    },
    26: {"open_jaw": 100.0},
}

EMOTION_ACTION_UNITS: dict[str, tuple[int, ...]] = {
    "neutral": (),
    "happy": (6, 12),
    "sad": (1, 4, 15),
    "angry": (4, 5, 7, 23),
    "surprise": (1, 2, 5, 26),
    "fear": (1, 2, 4, 5, 20, 26),
    "disgust": (9, 15, 16),
}

# FACS intensity of an action unit in an emotion's prototype, as a multiple of its
# ACTION_UNITS offsets (1 where not listed). Sad raises the inner brows strongly (AU1) with only
# a slight brow lowerer (AU4: a little squeeze, the outer ends not raised), so the brows slant
# up towards the middle instead of frowning as in anger; its lip corners go well down (AU15).
AU_INTENSITY: dict[str, dict[int, float]] = {"sad": {1: 1.4, 4: 0.35, 15: 1.25}}

# Extra, emotion-specific touches that are not action units of the prototype but are typical:
# droopy upper lids when sad.
_EXTRA: dict[str, dict[str, float]] = {"sad": {**_both("close_t_{}_eyelid", 300.0)}}

# How each emotion changes articulation: jaw amplitude, lip amplitude (spreading, rounding,
# protrusion) and the speed of the dominance functions.
ARTICULATION_STYLE: dict[str, dict[str, float]] = {
    "neutral": {"jaw": 1.0, "lips": 1.0, "rate": 1.0},
    "happy": {"jaw": 1.0, "lips": 0.85, "rate": 1.05},
    "sad": {"jaw": 0.75, "lips": 0.8, "rate": 0.8},
    "angry": {"jaw": 1.15, "lips": 1.1, "rate": 1.25},
    "surprise": {"jaw": 1.2, "lips": 1.0, "rate": 1.0},
    "fear": {"jaw": 0.9, "lips": 0.9, "rate": 1.15},
    "disgust": {"jaw": 0.85, "lips": 0.9, "rate": 0.95},
}


def expression_offsets(emotion: str) -> np.ndarray:
    """Return the constant expression of an emotion as FAP offsets in FAP_NAMES order."""
    _check(emotion)
    offsets = dict.fromkeys(FAP_NAMES, 0.0)
    intensity = AU_INTENSITY.get(emotion, {})
    for unit in EMOTION_ACTION_UNITS[emotion]:
        for name, value in ACTION_UNITS[unit].items():
            offsets[name] += intensity.get(unit, 1.0) * value
    for name, value in _EXTRA.get(emotion, {}).items():
        offsets[name] += value
    return np.array([offsets[n] for n in FAP_NAMES])


def emotion_targets(emotion: str) -> np.ndarray:
    """Return the viseme targets (V, len(FAP_NAMES)) of an emotion: articulation + expression.

    The lower lip of /p b m/ and /f v/ is then set so that the lips still close by the
    articulation's margin, whatever jaw drop or lip depression the expression adds.
    """
    style = ARTICULATION_STYLE[emotion] if emotion in ARTICULATION_STYLE else _check(emotion)
    articulation = articulatory_targets()
    targets = np.zeros((len(VISEMES), len(FAP_NAMES)))
    for j, name in enumerate(ARTICULATORY_FAPS):
        scale = style["jaw"] if name == "open_jaw" else style["lips"]
        if name == "raise_tongue_tip":
            scale = 1.0
        targets[:, FAP_NAMES.index(name)] = scale * articulation[:, j]
    targets += expression_offsets(emotion)[None, :]
    jaw, upper, lower = (
        FAP_NAMES.index(n) for n in ("open_jaw", "lower_t_midlip", "raise_b_midlip")
    )
    for viseme, margin in CLOSURE_MARGIN.items():
        row = VISEMES.index(viseme)
        targets[row, lower] = targets[row, jaw] - targets[row, upper] + margin
    return targets


def emotion_parameters(emotion: str) -> VisemeParameters:
    """Return the simulator's true Cohen-Massaro parameters for all FAPs (V, len(FAP_NAMES))."""
    return viseme_parameters(emotion_targets(emotion), ARTICULATION_STYLE[emotion]["rate"])


def _check(emotion: str) -> dict[str, float]:
    if emotion not in EMOTIONS:
        raise ValueError(f"unknown emotion {emotion!r}; expected one of {EMOTIONS}")
    return ARTICULATION_STYLE[emotion]
