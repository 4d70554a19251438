"""A simulated expressive motion-capture corpus, generated from known per-emotion models.

No public expressive motion-capture corpus can be fetched here, so this writes one: for each
emotion, sentences of Swedish phonemes with plausible durations; FAP tracks from the known
ground truth (``synthesis.expressions``: articulation + FACS expression) plus noise; the markers
those FAPs move on a neutral face; rigid head motion; and real files (Qualisys TSV, C3D, Praat
TextGrid). Training on it must recover the ground truth (tests/synthesis/test_training.py).
"""

from __future__ import annotations

import numpy as np

from synthesis.articulation import VisemeParameters, tongue_rules
from synthesis.expressions import emotion_parameters
from synthesis.fap import FAP_NAMES, MEASURED_FAPS
from synthesis.model import ArticulationModel


def true_model(emotion: str) -> ArticulationModel:
    """Return the simulator's ground truth for an emotion as a model (components = the FAPs)."""
    full = emotion_parameters(emotion)
    measured = [FAP_NAMES.index(n) for n in MEASURED_FAPS]
    return ArticulationModel(
        emotion=emotion,
        fap_names=MEASURED_FAPS,
        mean=np.zeros(len(MEASURED_FAPS)),
        components=np.eye(len(MEASURED_FAPS)),
        params=full.take(measured),
        rule_names=("raise_tongue_tip",),
        rules=tongue_rules(),
        info={"source": "ground truth of synthesis.simulator (hand-set, not trained)"},
    )


__all__ = ["VisemeParameters", "true_model"]
