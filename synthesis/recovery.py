"""How well a model trained on the simulated corpus recovers the simulator's known model.

Fresh sentences are drawn from the simulator; the trained model's tracks are compared with the
true noise-free ones, and its viseme targets and dominance parameters with the true ones.
``python -m synthesis.cli_model ship-models --report`` prints these figures for the shipped
models (synthesis/models/RECOVERY.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from synthesis.model import ArticulationModel, viseme_sequence
from synthesis.simulator import TEMPO, SimulationSettings, simulate_phones, true_model
from synthesis.visemes import VISEMES


def recovery(
    model: ArticulationModel,
    rng: np.random.Generator,
    *,
    sentences: int = 20,
    min_count: int = 20,
) -> dict[str, Any]:
    """Compare a model trained on simulated data with the simulator's truth on fresh sentences.

    Returns, per measured FAP, the RMSE (FAP units) between the model's and the true noise-free
    tracks, the true range over these sentences and their ratio; the recovered viseme targets
    in FAP space against the true ones; and the first component's dominance parameters against
    the true ones. Targets and dominances are compared for the visemes that occur at least
    ``min_count`` times in these sentences.
    """
    truth = true_model(model.emotion)
    settings = SimulationSettings()
    true_tracks, predicted = [], []
    counts = np.zeros(len(VISEMES))
    for _ in range(sentences):
        phones = simulate_phones(rng, tempo=TEMPO[model.emotion], words=settings.words)
        true_tracks.append(truth.predict(phones).select(model.fap_names).values)
        predicted.append(model.predict(phones).select(model.fap_names).values)
        np.add.at(counts, viseme_sequence(phones).viseme, 1)
    a, b = np.concatenate(true_tracks), np.concatenate(predicted)
    rmse = np.sqrt(((a - b) ** 2).mean(axis=0))
    span = a.max(axis=0) - a.min(axis=0)
    recovered = model.mean + model.params.target @ model.components  # (V, FAPs)
    true_targets = truth.params.target  # (V, MEASURED_FAPS), the same order
    frequent = counts >= min_count
    if not frequent.any():
        raise ValueError(f"no viseme occurs {min_count} times in {sentences} sentences")
    moving = span > 20.0
    target_error = np.abs(recovered - true_targets)[frequent][:, moving]
    return {
        "emotion": model.emotion,
        "sentences": sentences,
        "dominance_first_component": _dominance_recovery(model, truth, frequent),
        "rmse": dict(zip(model.fap_names, rmse.round(2).tolist(), strict=True)),
        "true_range": dict(zip(model.fap_names, span.round(1).tolist(), strict=True)),
        "rmse_over_range": {
            n: round(float(r / s), 4)
            for n, r, s in zip(model.fap_names, rmse, span, strict=True)
            if s > 20.0
        },
        "target_abs_error_median": round(float(np.median(target_error)), 2),
        "target_abs_error_p90": round(float(np.percentile(target_error, 90)), 2),
        "targets": {
            VISEMES[v]: {
                n: [round(float(recovered[v, j]), 1), round(float(true_targets[v, j]), 1)]
                for j, n in enumerate(model.fap_names)
                if moving[j]
            }
            for v in np.flatnonzero(frequent)
        },
    }


def _dominance_recovery(
    model: ArticulationModel, truth: ArticulationModel, frequent: np.ndarray
) -> dict[str, dict[str, list[float]]]:
    """Return recovered vs true alpha, theta, phi, c of the first component per frequent viseme.

    The truth gives every FAP of a viseme one dominance function, so any component should find
    it; alphas matter only relative to each other, so both are divided by their geometric mean
    over the frequent visemes.
    """
    rows = np.flatnonzero(frequent)
    got, want = model.params.take([0]), truth.params.take([0])

    def relative(alpha: np.ndarray) -> np.ndarray:
        return alpha[rows, 0] / np.exp(np.log(alpha[rows, 0]).mean())

    out = {}
    for k, v in enumerate(rows):
        out[VISEMES[v]] = {
            "alpha_relative": [
                round(float(relative(got.alpha)[k]), 2),
                round(float(relative(want.alpha)[k]), 2),
            ],
            "theta": [round(float(got.theta[v, 0]), 1), round(float(want.theta[v, 0]), 1)],
            "phi": [round(float(got.phi[v, 0]), 1), round(float(want.phi[v, 0]), 1)],
            "c": [round(float(got.shape[v, 0]), 2), round(float(want.shape[v, 0]), 2)],
        }
    return out
