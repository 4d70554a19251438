"""Integration models for the crossed audio x visual design: FLMP, WTAV, saturated (section 3).

The fuzzy logical model of perception with the relative goodness rule,
P(R_j | A_i, V_k) = a_ij v_kj / sum_m a_im v_km, is a main-effects multinomial logit
(Crowther, Batchelder & Hu 1995), fitted here by maximum likelihood on the cell counts.
The weighted-averaging model (WTAV) is P = w A_i + (1 - w) V_k with probability vectors
A_i and V_k. Both are fitted pooled over participants; the likelihood-ratio tests treat the
answers as independent and are descriptive; the participant-fold cross-validated
log-likelihood is the fairer comparison (Andersen & Winther 2020).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import optimize, stats

from analysis.coding import codes_of, count_cells
from analysis.errors import InsufficientDataError

N_FOLDS = 10


@dataclass(frozen=True)
class Fit:
    """A fitted model: predicted response probabilities per cell and its free parameters."""

    probabilities: np.ndarray
    parameters: int
    theta: np.ndarray | None = None


def cell_counts(
    df: pd.DataFrame,
    *,
    audio: str,
    visual: str,
    response: str,
    audio_levels: Sequence[str],
    visual_levels: Sequence[str],
    labels: Sequence[str],
    participant: str | None = None,
) -> np.ndarray:
    """Count answers per (participant,) audio, visual level and response.

    Parameters
    ----------
    df : DataFrame
    audio, visual, response : str
        Column names.
    audio_levels, visual_levels, labels : sequence of str
    participant : str, optional
        When given, a leading participant axis is added.

    Returns
    -------
    ndarray
        Shape ``(nA, nV, R)`` or ``(P, nA, nV, R)``.
    """
    codes = [
        codes_of(df[audio], audio_levels, column=audio),
        codes_of(df[visual], visual_levels, column=visual),
        codes_of(df[response], labels, column=response),
    ]
    sizes = [len(audio_levels), len(visual_levels), len(labels)]
    if participant is not None:
        _, pcodes = np.unique(df[participant].astype(str).to_numpy(), return_inverse=True)
        codes.insert(0, pcodes)
        sizes.insert(0, int(pcodes.max()) + 1)
    return count_cells(codes, sizes).astype(float)


def log_likelihood(counts: np.ndarray, probabilities: np.ndarray) -> float:
    """Return sum count x ln p, the multinomial log-likelihood without its constant.

    Parameters
    ----------
    counts, probabilities : ndarray of the same shape (..., R)

    Returns
    -------
    float
    """
    with np.errstate(divide="ignore"):
        logs = np.log(np.clip(probabilities, 1e-300, None))
    return float(np.sum(np.where(counts > 0, counts * logs, 0.0)))


def _present(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    totals = counts.sum(axis=-1)
    return totals.sum(axis=1) > 0, totals.sum(axis=0) > 0


def fit_saturated(counts: np.ndarray) -> Fit:
    """Fit one free response distribution per (audio, visual) cell.

    Parameters
    ----------
    counts : ndarray of shape (nA, nV, R)

    Returns
    -------
    Fit
    """
    totals = counts.sum(axis=-1, keepdims=True)
    probs = np.where(totals > 0, counts / np.maximum(totals, 1), 1.0 / counts.shape[-1])
    return Fit(probs, int((totals > 0).sum()) * (counts.shape[-1] - 1))


def fit_single_channel(counts: np.ndarray, *, channel: str) -> Fit:
    """Fit response distributions that depend on one channel only (``audio`` or ``visual``).

    Parameters
    ----------
    counts : ndarray of shape (nA, nV, R)
    channel : str

    Returns
    -------
    Fit
    """
    axis = 1 if channel == "audio" else 0
    margin = counts.sum(axis=axis, keepdims=True)
    totals = margin.sum(axis=-1, keepdims=True)
    probs = np.where(totals > 0, margin / np.maximum(totals, 1), 1.0 / counts.shape[-1])
    return Fit(
        np.broadcast_to(probs, counts.shape).copy(),
        int((totals > 0).sum()) * (counts.shape[-1] - 1),
    )


def fit_flmp(counts: np.ndarray, start: np.ndarray | None = None) -> Fit:
    """Fit the FLMP as a main-effects multinomial logit, response ~ audio + visual.

    Parameters
    ----------
    counts : ndarray of shape (nA, nV, R)
    start : ndarray, optional
        Starting parameters (e.g. a previous fit's ``theta``).

    Returns
    -------
    Fit
    """
    n_a, n_v, n_r = counts.shape
    has_a, has_v = _present(counts)
    # Design: intercept, audio dummies, visual dummies (first present level as reference).
    a_cols = np.flatnonzero(has_a)[1:]
    v_cols = np.flatnonzero(has_v)[1:]
    rows = [(i, k) for i in range(n_a) for k in range(n_v)]
    design = np.zeros((len(rows), 1 + len(a_cols) + len(v_cols)))
    design[:, 0] = 1
    for r, (i, k) in enumerate(rows):
        design[r, 1 + np.flatnonzero(a_cols == i)] = 1
        design[r, 1 + len(a_cols) + np.flatnonzero(v_cols == k)] = 1
    y = counts.reshape(len(rows), n_r)
    n = y.sum(axis=1, keepdims=True)
    n_par = design.shape[1]

    def objective(theta: np.ndarray) -> tuple[float, np.ndarray]:
        beta = np.column_stack([np.zeros(n_par), theta.reshape(n_par, n_r - 1)])
        eta = design @ beta
        logp = _log_softmax(eta)
        grad = design.T @ (n * np.exp(logp) - y)
        return -float(np.sum(y * logp)), grad[:, 1:].ravel()

    theta = _minimise(objective, _start(start, n_par * (n_r - 1)))
    probs = _softmax_rows(design, theta, n_par, n_r)
    return Fit(probs.reshape(counts.shape), n_par * (n_r - 1), theta)


def _start(start: np.ndarray | None, size: int, default: np.ndarray | None = None) -> np.ndarray:
    if start is not None and start.shape == (size,):
        return start
    return np.zeros(size) if default is None else default


def _log_softmax(x: np.ndarray) -> np.ndarray:
    # By hand: scipy.special's versions cost ~100 us a call, which dominates these small fits.
    shifted = x - x.max(axis=-1, keepdims=True)
    return shifted - np.log(np.exp(shifted).sum(axis=-1, keepdims=True))


def _softmax(x: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.exp(_log_softmax(x))


def _softmax_rows(design: np.ndarray, theta: np.ndarray, n_par: int, n_r: int) -> np.ndarray:
    beta = np.column_stack([np.zeros(n_par), theta.reshape(n_par, n_r - 1)])
    return _softmax(design @ beta, axis=1)


def _minimise(objective: Callable, start: np.ndarray) -> np.ndarray:
    res = optimize.minimize(
        objective,
        start,
        jac=True,
        method="L-BFGS-B",
        options={"maxiter": 5000, "gtol": 1e-7, "ftol": 1e-12},
    )
    return res.x


def fit_wtav(counts: np.ndarray, start: np.ndarray | None = None) -> Fit:
    """Fit the weighted-averaging model P = w A_i + (1 - w) V_k.

    Parameters
    ----------
    counts : ndarray of shape (nA, nV, R)
    start : ndarray, optional
        Starting parameters (e.g. a previous fit's ``theta``).

    Returns
    -------
    Fit
        With (nA + nV - 1)(R - 1) free parameters: one response vector can move between
        the channels' terms without changing any prediction.
    """
    n_a, n_v, n_r = counts.shape
    has_a, has_v = _present(counts)
    audio = fit_single_channel(counts, channel="audio").probabilities[:, 0, :]
    visual = fit_single_channel(counts, channel="visual").probabilities[0, :, :]
    default = np.concatenate([np.log(audio + 0.05).ravel(), np.log(visual + 0.05).ravel(), [0]])

    def unpack(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        a = _softmax(theta[: n_a * n_r].reshape(n_a, n_r), axis=1)
        v = _softmax(theta[n_a * n_r : -1].reshape(n_v, n_r), axis=1)
        # The logistic written with tanh: no overflow when the weight runs to 0 or 1, as
        # it does on sparse counts.
        return a, v, float(0.5 * (1 + np.tanh(0.5 * theta[-1])))

    def predict(theta: np.ndarray) -> np.ndarray:
        a, v, w = unpack(theta)
        return w * a[:, None, :] + (1 - w) * v[None, :, :]

    def objective(theta: np.ndarray) -> tuple[float, np.ndarray]:
        a, v, w = unpack(theta)
        probs = np.clip(w * a[:, None, :] + (1 - w) * v[None, :, :], 1e-300, None)
        ratio = counts / probs
        g_a, g_v = ratio.sum(axis=1), ratio.sum(axis=0)
        # Chain rule through the softmax: d a_j / d theta_m = a_j (delta_jm - a_m).
        grad_a = w * a * (g_a - (g_a * a).sum(axis=1, keepdims=True))
        grad_v = (1 - w) * v * (g_v - (g_v * v).sum(axis=1, keepdims=True))
        grad_w = w * (1 - w) * float(np.sum(ratio * (a[:, None, :] - v[None, :, :])))
        value = -log_likelihood(counts, probs)
        return value, -np.concatenate([grad_a.ravel(), grad_v.ravel(), [grad_w]])

    theta = _minimise(objective, _start(start, len(default), default.astype(float)))
    return Fit(predict(theta), int((has_a.sum() + has_v.sum() - 1) * (n_r - 1)), theta)


MODELS: dict[str, Callable[..., Fit]] = {
    "FLMP (main-effects logit)": fit_flmp,
    "WTAV (weighted averaging)": fit_wtav,
    "saturated (audio x visual)": lambda c, start=None: fit_saturated(c),
    "audio only": lambda c, start=None: fit_single_channel(c, channel="audio"),
    "visual only": lambda c, start=None: fit_single_channel(c, channel="visual"),
}


def rmsd(counts: np.ndarray, probabilities: np.ndarray) -> float:
    """Return the root mean squared deviation of observed from predicted proportions.

    Parameters
    ----------
    counts, probabilities : ndarray of shape (nA, nV, R)
        Only cells with answers count (Massaro's convention).

    Returns
    -------
    float
    """
    totals = counts.sum(axis=-1)
    used = totals > 0
    observed = counts[used] / totals[used][:, None]
    return float(np.sqrt(np.mean((observed - probabilities[used]) ** 2)))


def model_table(
    counts: np.ndarray,
    *,
    by_participant: np.ndarray | None = None,
    rng: np.random.Generator | None = None,
) -> pd.DataFrame:
    """Fit every integration model and compare them.

    Parameters
    ----------
    counts : ndarray of shape (nA, nV, R)
        Pooled cell counts.
    by_participant : ndarray of shape (P, nA, nV, R), optional
        Per-participant counts for the participant-fold cross-validation.
    rng : numpy.random.Generator, optional
        Assigns participants to folds.

    Returns
    -------
    DataFrame
        Columns ``model, parameters, loglik, neg_loglik, AIC, BIC, RMSD, cv_loglik``.

    Raises
    ------
    InsufficientDataError
        Without answers, or when every answer is the same label.
    """
    n_answers = counts.sum()
    if n_answers == 0:
        raise InsufficientDataError("integration models: no forced-choice answers")
    if np.count_nonzero(counts.sum(axis=(0, 1))) < 2:
        raise InsufficientDataError(
            "every answer so far is the same label: each model predicts it perfectly, so "
            "the models cannot be compared"
        )
    folds = _folds(by_participant, rng)
    rows = []
    for name, fit in MODELS.items():
        result = fit(counts)
        ll = log_likelihood(counts, result.probabilities)
        rows.append(
            {
                "model": name,
                "parameters": result.parameters,
                "loglik": ll,
                "neg_loglik": -ll,
                "AIC": 2 * result.parameters - 2 * ll,
                "BIC": result.parameters * np.log(n_answers) - 2 * ll,
                "RMSD": rmsd(counts, result.probabilities),
                "cv_loglik": _cross_validated(fit, by_participant, folds, result.theta),
            }
        )
    return pd.DataFrame(rows)


def _folds(by_participant: np.ndarray | None, rng: np.random.Generator | None) -> np.ndarray:
    if by_participant is None or len(by_participant) < 2:
        return np.array([], dtype=int)
    rng = rng if rng is not None else np.random.default_rng(0)
    k = min(N_FOLDS, len(by_participant))
    return rng.permutation(np.arange(len(by_participant)) % k)


def _cross_validated(
    fit: Callable[..., Fit],
    by_participant: np.ndarray | None,
    folds: np.ndarray,
    start: np.ndarray | None,
) -> float:
    if by_participant is None or len(folds) == 0:
        return float("nan")
    total = 0.0
    for fold in np.unique(folds):
        held_out = by_participant[folds == fold].sum(axis=0)
        training = by_participant[folds != fold].sum(axis=0)
        # Cells never seen in training are predicted uniformly by the saturated model; a
        # small floor keeps a zero prediction for an unseen response finite.
        probs = np.clip(fit(training, start=start).probabilities, 1e-6, None)
        probs = probs / probs.sum(axis=-1, keepdims=True)
        total += log_likelihood(held_out, probs)
    return total


def lr_tests(models: pd.DataFrame) -> pd.DataFrame:
    """Likelihood-ratio tests between the nested models of :func:`model_table`.

    Parameters
    ----------
    models : DataFrame
        Output of :func:`model_table`.

    Returns
    -------
    DataFrame
        Columns ``test, restricted, general, LR, df, p``.
    """
    by_name = models.set_index("model")
    flmp, sat = "FLMP (main-effects logit)", "saturated (audio x visual)"
    pairs = [
        ("audio x visual interaction (FLMP vs saturated)", flmp, sat),
        ("effect of the visual channel (audio only vs FLMP)", "audio only", flmp),
        ("effect of the audio channel (visual only vs FLMP)", "visual only", flmp),
    ]
    rows = []
    for test, restricted, general in pairs:
        lr = max(0.0, 2 * (by_name.loc[general, "loglik"] - by_name.loc[restricted, "loglik"]))
        df = int(by_name.loc[general, "parameters"] - by_name.loc[restricted, "parameters"])
        rows.append(
            {
                "test": test,
                "restricted": restricted,
                "general": general,
                "LR": lr,
                "df": df,
                "p": float(stats.chi2.sf(lr, df)) if df > 0 else np.nan,
            }
        )
    return pd.DataFrame(rows)
