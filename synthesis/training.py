"""Training the articulatory control model of one emotion on measured tracks (paper section 4.3).

Per emotion: a PCA of the training sentences' FAP frames keeps the components that explain 99 %
of the variance; each component gets one Cohen-Massaro parameter set per viseme class. The
error is the summed squared distance between measured and predicted component tracks over the
training sentences; scipy's L-BFGS-B minimises it with the analytic gradient below (checked
against finite differences in tests/synthesis/test_training.py). After every iteration the error
over the held-out test sentences is measured, and training stops once it has not fallen for
``patience`` iterations; the parameters with the lowest test error are kept.

Optimised in log space: alpha, theta and phi (positive); c is bounded to [0.5, 2]. Scaling all
alphas of a component by one factor leaves the model unchanged, so a small penalty on the mean
log alpha of each component pins that direction at 0 without biasing their ratios.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from scipy.optimize import OptimizeResult, minimize

from synthesis.articulation import VisemeParameters, tongue_rules
from synthesis.coarticulation import dominance_terms
from synthesis.fap import FapTracks
from synthesis.model import ArticulationModel, VisemeSequence, segments_of, viseme_sequence
from synthesis.pca import Pca, fit_pca
from synthesis.phones import Phone
from synthesis.visemes import VISEMES

_N_FIELDS = 5  # target, log alpha, log theta, log phi, c
LOG_ALPHA_BOUNDS = (-7.0, 7.0)
LOG_RATE_BOUNDS = (np.log(0.5), np.log(400.0))  # 1/s**c
SHAPE_BOUNDS = (0.5, 2.0)
ALPHA_ANCHOR = 1.0  # weight of the penalty on each component's mean log alpha


@dataclass(frozen=True)
class Utterance:
    """One sentence for training: its viseme segments, frame times and measured tracks (F, P)."""

    sequence: VisemeSequence
    times: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class Recording:
    """A labelled recording: its time-aligned phones and measured FAP tracks."""

    name: str
    phones: list[Phone]
    tracks: FapTracks


@dataclass
class TrainingReport:
    """What training did: iterations, errors per iteration and the figures of the kept model."""

    iterations: int = 0
    train_loss: list[float] = field(default_factory=list)
    test_loss: list[float] = field(default_factory=list)
    best_iteration: int = 0
    stopped_early: bool = False
    seconds: float = 0.0


def pack(params: VisemeParameters) -> np.ndarray:
    """Return the optimiser's vector: targets, log alpha, log theta, log phi and c, flattened."""
    return np.concatenate(
        [
            params.target.ravel(),
            np.log(params.alpha).ravel(),
            np.log(params.theta).ravel(),
            np.log(params.phi).ravel(),
            params.shape.ravel(),
        ]
    )


def unpack(x: np.ndarray, n_params: int) -> VisemeParameters:
    """Return the parameter sets (V, n_params) encoded in an optimiser vector."""
    target, log_alpha, log_theta, log_phi, shape = np.asarray(x).reshape(
        _N_FIELDS, len(VISEMES), n_params
    )
    return VisemeParameters(target, np.exp(log_alpha), np.exp(log_theta), np.exp(log_phi), shape)


def bounds(n_params: int) -> list[tuple[float | None, float | None]]:
    """Return L-BFGS-B bounds matching pack()'s layout."""
    size = len(VISEMES) * n_params
    return (
        [(None, None)] * size
        + [LOG_ALPHA_BOUNDS] * size
        + [LOG_RATE_BOUNDS] * (2 * size)
        + [SHAPE_BOUNDS] * size
    )


def utterance_error(
    x: np.ndarray, utterance: Utterance, n_params: int, weight: np.ndarray | None = None
) -> float:
    """Return the (weighted) summed squared error of one utterance (no gradient)."""
    params = unpack(x, n_params)
    terms = dominance_terms(utterance.times, segments_of(utterance.sequence, params))
    z = _blend(terms.weights, params.target[utterance.sequence.viseme].T)[0]
    weight = np.ones(n_params) if weight is None else np.asarray(weight, dtype=float)
    return float(np.sum(weight[:, None] * (z - utterance.values.T) ** 2))


def _blend(weights: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return z (P, F) and the normalised weights A = w / sum w (P, F, S)."""
    shares = weights / weights.sum(axis=2, keepdims=True)
    return np.matmul(shares, target[:, :, None])[:, :, 0], shares


def loss_and_gradient(
    x: np.ndarray,
    utterances: Sequence[Utterance],
    n_params: int,
    weight: np.ndarray | None = None,
) -> tuple[float, np.ndarray]:
    """Return the summed squared error over utterances (plus the alpha anchor) and its gradient.

    With A_s = D_s / sum D and z = sum_s A_s T_s: dz/dT_s = A_s, dz/dlog alpha_s = A_s (T_s - z),
    and every other parameter enters through log D_s = log alpha_s - rate_s |tau|**c_s, so
    dz/dlog rate_s = -A_s (T_s - z) rate_s |tau|**c_s (theta before the centre, phi after) and
    dz/dc_s = -A_s (T_s - z) rate_s |tau|**c_s log|tau|. ``weight`` (P,) scales each
    parameter's squared error (fit() uses it to optimise in standardised units).
    """
    params = unpack(x, n_params)
    weight = np.ones(n_params) if weight is None else np.asarray(weight, dtype=float)
    n_visemes = len(VISEMES)
    grad = np.zeros((_N_FIELDS, n_params, n_visemes))
    loss = 0.0
    for utterance in utterances:
        rows = utterance.sequence.viseme
        terms = dominance_terms(utterance.times, segments_of(utterance.sequence, params))
        target = params.target[rows].T  # (P, S)
        z, shares = _blend(terms.weights, target)
        residual = z - utterance.values.T  # (P, F)
        loss += float(np.sum(weight[:, None] * residual**2))
        g_share = shares * (2.0 * weight[:, None] * residual)[:, :, None]  # (P, F, S)
        d_target = g_share.sum(axis=1)
        g_alpha = g_share * (target[:, None, :] - z[:, :, None])
        d_log_alpha = g_alpha.sum(axis=1)
        g_rate = g_alpha * terms.decay
        before = terms.before.astype(float)
        d_log_theta = -np.einsum("pfs,fs->ps", g_rate, before)
        d_log_phi = -g_rate.sum(axis=1) - d_log_theta
        d_shape = -np.einsum("pfs,fs->ps", g_rate, terms.log_abs_tau)
        for k, d in enumerate((d_target, d_log_alpha, d_log_theta, d_log_phi, d_shape)):
            # Segments share their viseme's parameters: sum their gradients per viseme.
            np.add.at(grad[k], (slice(None), rows), d)
    log_alpha_mean = np.log(params.alpha).mean(axis=0)  # (P,)
    loss += ALPHA_ANCHOR * float(np.sum(log_alpha_mean**2))
    grad[1] += (2.0 * ALPHA_ANCHOR * log_alpha_mean / n_visemes)[:, None]
    return loss, grad.transpose(0, 2, 1).ravel()


def initial_parameters(utterances: Sequence[Utterance], n_params: int) -> VisemeParameters:
    """Return a starting point: each viseme's target is the mean track value at its centres."""
    sums = np.zeros((len(VISEMES), n_params))
    counts = np.zeros(len(VISEMES))
    overall = np.concatenate([u.values for u in utterances]).mean(axis=0)
    for u in utterances:
        frames = np.clip(np.searchsorted(u.times, u.sequence.centre), 0, len(u.times) - 1)
        np.add.at(sums, u.sequence.viseme, u.values[frames])
        np.add.at(counts, u.sequence.viseme, 1.0)
    target = np.where(counts[:, None] > 0, sums / np.maximum(counts, 1)[:, None], overall)
    ones = np.ones_like(target)
    return VisemeParameters(target, ones, 15.0 * ones, 15.0 * ones, ones.copy())


def fit(
    train: Sequence[Utterance],
    test: Sequence[Utterance],
    *,
    init: VisemeParameters | None = None,
    max_iter: int = 300,
    patience: int = 15,
    progress: Callable[[int, float, float], None] | None = None,
) -> tuple[VisemeParameters, TrainingReport]:
    """Return the parameters with the lowest test error found by L-BFGS-B, and a report."""
    n_params = train[0].values.shape[1]
    # Optimise in standardised units (targets of order 1, like the log rates) with the error
    # weighted back by each parameter's variance: the same minimum, better conditioned steps.
    scale = np.concatenate([u.values for u in train]).std(axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    weight = scale**2
    train, test = _standardised(train, scale), _standardised(test, scale)
    first = init if init is not None else initial_parameters(train, n_params)
    if init is not None:
        first = replace(init, target=init.target / scale)
    start = pack(first)
    report = TrainingReport()
    best = {"x": start.copy(), "test": _total_error(start, test, n_params, weight)}
    clock = time.perf_counter()

    def after_iteration(intermediate_result: OptimizeResult) -> None:
        report.iterations += 1
        test_error = _total_error(intermediate_result.x, test, n_params, weight)
        report.train_loss.append(float(intermediate_result.fun))
        report.test_loss.append(test_error)
        if progress is not None:
            progress(report.iterations, float(intermediate_result.fun), test_error)
        if test_error < best["test"]:
            best.update(x=intermediate_result.x.copy(), test=test_error)
            report.best_iteration = report.iterations
        elif report.iterations - report.best_iteration >= patience:
            report.stopped_early = True
            raise StopIteration

    minimize(
        loss_and_gradient,
        start,
        args=(train, n_params, weight),
        jac=True,
        method="L-BFGS-B",
        bounds=bounds(n_params),
        callback=after_iteration,
        options={"maxiter": max_iter},
    )
    report.seconds = time.perf_counter() - clock
    fitted = unpack(best["x"], n_params)
    return replace(fitted, target=fitted.target * scale), report


def _standardised(utterances: Sequence[Utterance], scale: np.ndarray) -> list[Utterance]:
    return [Utterance(u.sequence, u.times, u.values / scale) for u in utterances]


def _total_error(
    x: np.ndarray, utterances: Sequence[Utterance], n_params: int, weight: np.ndarray
) -> float:
    return sum(utterance_error(x, u, n_params, weight) for u in utterances)


def utterances_for(
    recordings: Sequence[Recording], pca: Pca, alphabet: str | None = None
) -> list[Utterance]:
    """Return the recordings as training utterances in the PCA's component space."""
    return [
        Utterance(viseme_sequence(r.phones, alphabet), r.tracks.times, pca.project(r.tracks.values))
        for r in recordings
    ]


def rmse_by_fap(model: ArticulationModel, recordings: Sequence[Recording]) -> dict[str, float]:
    """Return the model's RMSE (FAP units) per measured FAP over recordings."""
    squared = np.zeros(len(model.fap_names))
    frames = 0
    for r in recordings:
        predicted = model.predict(r.phones, fps=r.tracks.fps, duration=r.tracks.duration)
        measured = r.tracks.select(model.fap_names).values
        n = min(len(measured), len(predicted.values))
        squared += np.sum((predicted.select(model.fap_names).values[:n] - measured[:n]) ** 2, 0)
        frames += n
    return dict(zip(model.fap_names, np.sqrt(squared / frames).round(3).tolist(), strict=True))


def train_model(
    train: Sequence[Recording],
    test: Sequence[Recording],
    *,
    emotion: str,
    explained: float = 0.99,
    max_components: int | None = None,
    max_iter: int = 300,
    patience: int = 15,
    alphabet: str | None = None,
    info: dict[str, Any] | None = None,
    progress: Callable[[int, float, float], None] | None = None,
) -> tuple[ArticulationModel, TrainingReport]:
    """Return the model of one emotion trained on recordings, stopped on the test recordings."""
    if not train or not test:
        raise ValueError("training needs at least one training and one test recording")
    names = train[0].tracks.names
    frames = np.concatenate([r.tracks.values for r in train])
    pca = fit_pca(frames, explained=explained, max_components=max_components)
    params, report = fit(
        utterances_for(train, pca, alphabet),
        utterances_for(test, pca, alphabet),
        max_iter=max_iter,
        patience=patience,
        progress=progress,
    )
    model = ArticulationModel(
        emotion=emotion,
        fap_names=names,
        mean=pca.mean,
        components=pca.components,
        params=params,
        rule_names=("raise_tongue_tip",),
        rules=tongue_rules(),
        info={},
    )
    test_rmse = rmse_by_fap(model, test)
    summary = {
        **(info or {}),
        "emotion": emotion,
        "n_train": len(train),
        "n_test": len(test),
        "n_components": int(pca.components.shape[0]),
        "variance_explained": round(float(pca.variance_ratio.sum()), 5),
        "iterations": report.iterations,
        "best_iteration": report.best_iteration,
        "stopped_early": report.stopped_early,
        "train_seconds": round(report.seconds, 2),
        "test_rmse_fap_units": test_rmse,
        "rule_based": {"raise_tongue_tip": "hand-set table synthesis.articulation (not trained)"},
    }
    return ArticulationModel(
        emotion, names, pca.mean, pca.components, params, model.rule_names, model.rules, summary
    ), report
