"""The Cohen-Massaro (1993) coarticulation model: dominance functions blending segment targets.

Segment i has, for each parameter p, a target ``T[i, p]`` and a dominance function

    D_ip(t) = alpha_ip * exp(-theta_ip * |t - tau_i| ** c_ip)   for t <= tau_i (anticipation)
    D_ip(t) = alpha_ip * exp(-phi_ip * |t - tau_i| ** c_ip)     for t >  tau_i (carry-over)

where tau_i is the segment's centre; the trajectory is ``z_p(t) = sum_i D_ip T_ip / sum_i D_ip``.

Arrays are laid out (parameters, frames, segments) so that the sums over segments run along
contiguous memory, and the rate term is computed as ``exp(c * log|tau| + log rate)``. For
training, dominances stay in the log domain until they are divided by the dominance of each
frame's nearest segment: the ratio is unchanged, and frames far from every centre no longer
underflow to 0/0 (trajectory() does this only for the frames that need it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# |t - tau| is floored here before its log so that the frame at a centre gives |tau|**c = 0
# without a log(0) warning; (1e-12 s) ** 0.5 = 1e-6, far below any rate's scale.
_TINY = 1e-12
# Below this sum of dominances a frame is recomputed with normalised dominances.
_UNDERFLOW = 1e-250


@dataclass(frozen=True)
class Segments:
    """Per-segment model parameters, each of shape (n_segments, n_parameters), and centres."""

    centre: np.ndarray  # (S,) seconds
    target: np.ndarray  # (S, P)
    alpha: np.ndarray  # (S, P) magnitude, > 0
    theta: np.ndarray  # (S, P) anticipatory rate (before the centre), > 0
    phi: np.ndarray  # (S, P) carry-over rate (after the centre), > 0
    shape: np.ndarray  # (S, P) exponent c, > 0


@dataclass(frozen=True)
class DominanceTerms:
    """The pieces of a trajectory that its gradient (``synthesis.training``) reuses.

    ``weights`` are the dominances divided by a per-frame constant, (P, F, S); ``decay`` is
    ``rate * |tau| ** c`` (P, F, S); ``before`` marks frames before a segment's centre (F, S),
    where theta applies; ``log_abs_tau`` is (F, S).
    """

    weights: np.ndarray
    decay: np.ndarray
    before: np.ndarray
    log_abs_tau: np.ndarray


def dominance(
    t: np.ndarray | float,
    centre: float,
    alpha: float,
    theta: float,
    phi: float,
    shape: float,
) -> np.ndarray:
    """Return one segment's dominance at times t (the definition, for tests and plots)."""
    tau = centre - np.asarray(t, dtype=float)
    rate = np.where(tau >= 0, theta, phi)
    return alpha * np.exp(-rate * np.abs(tau) ** shape)


def _by_parameter(per_segment: np.ndarray) -> np.ndarray:
    """Return an (S, P) array as a contiguous (P, 1, S) one (strided operands are 2x slower)."""
    return np.ascontiguousarray(per_segment.T)[:, None, :]


def dominance_terms(times: np.ndarray, segments: Segments) -> DominanceTerms:
    """Return the normalised dominances of every segment at every frame, with their pieces."""
    times = np.asarray(times, dtype=float)
    if segments.centre.size == 0:
        raise ValueError("a trajectory needs at least one segment")
    tau = segments.centre[None, :] - times[:, None]  # (F, S); > 0 before the centre
    before = tau >= 0
    log_abs_tau = np.log(np.maximum(np.abs(tau), _TINY))
    log_theta, log_phi = _by_parameter(np.log(segments.theta)), _by_parameter(np.log(segments.phi))
    # In-place steps: at these sizes fresh arrays cost as much as the arithmetic.
    exponent = _by_parameter(segments.shape) * log_abs_tau
    exponent += log_phi
    np.add(exponent, log_theta - log_phi, out=exponent, where=before[None, :, :])
    decay = np.exp(exponent, out=exponent)
    log_alpha = _by_parameter(np.log(segments.alpha))
    # The nearest segment's log dominance is within a few e-folds of the frame's largest one,
    # and cheaper to find than a max over all segments.
    nearest = np.abs(tau).argmin(axis=1)  # (F,)
    frames = np.arange(times.size)
    reference = log_alpha[:, 0, nearest] - decay[:, frames, nearest]  # (P, F)
    weights = np.subtract(log_alpha, decay)
    weights -= reference[:, :, None]
    np.exp(weights, out=weights)
    return DominanceTerms(weights, decay, before, log_abs_tau)


def blend(terms: DominanceTerms, target: np.ndarray) -> np.ndarray:
    """Return z (P, F): the dominance-weighted average of the segments' targets (S, P)."""
    numerator = np.matmul(terms.weights, np.ascontiguousarray(target.T)[:, :, None])[:, :, 0]
    return numerator / terms.weights.sum(axis=2)


def trajectory(times: np.ndarray, segments: Segments) -> np.ndarray:
    """Return the blended trajectories z (n_frames, n_parameters) at the given times.

    The fast path skips the per-frame normalisation of dominance_terms() (two passes fewer over
    the frames x segments x parameters array) and computes numerator and denominator in one
    matrix product; frames where every dominance underflows are redone the careful way.
    """
    times = np.asarray(times, dtype=float)
    if segments.centre.size == 0:
        raise ValueError("a trajectory needs at least one segment")
    tau = segments.centre[None, :] - times[:, None]
    log_abs_tau = np.log(np.maximum(np.abs(tau), _TINY))
    exponent = np.where(
        tau >= 0, _by_parameter(np.log(segments.theta)), _by_parameter(np.log(segments.phi))
    )
    exponent += _by_parameter(segments.shape) * log_abs_tau
    np.exp(exponent, out=exponent)
    np.subtract(_by_parameter(np.log(segments.alpha)), exponent, out=exponent)
    weights = np.exp(exponent, out=exponent)
    target_and_one = np.ones((segments.target.shape[1], segments.target.shape[0], 2))
    target_and_one[:, :, 0] = segments.target.T
    both = np.matmul(weights, target_and_one)  # (P, F, 2): sum D T and sum D
    z = both[:, :, 0] / np.maximum(both[:, :, 1], np.finfo(float).tiny)
    underflow = np.flatnonzero((both[:, :, 1] < _UNDERFLOW).any(axis=0))
    if underflow.size:
        z[:, underflow] = blend(dominance_terms(times[underflow], segments), segments.target)
    return z.T
