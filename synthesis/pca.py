"""Principal components of FAP streams: fewer, less co-dependent parameters to model.

Neighbouring facial points move together, so FAPs are far from independent; the paper ran one
PCA per emotion and kept the components explaining 99 % of the variance (10 in its corpus), and
modelled each component with its own Cohen-Massaro parameters (section 4.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Pca:
    """A PCA basis: mean (n,), orthonormal components (K, n), their variances and shares."""

    mean: np.ndarray
    components: np.ndarray
    variance: np.ndarray
    variance_ratio: np.ndarray

    def project(self, values: np.ndarray) -> np.ndarray:
        """Return component scores (N, K) of values (N, n)."""
        return (np.asarray(values) - self.mean) @ self.components.T

    def reconstruct(self, scores: np.ndarray) -> np.ndarray:
        """Return values (N, n) from component scores (N, K)."""
        return self.mean + np.asarray(scores) @ self.components


def fit_pca(
    values: np.ndarray, *, explained: float = 0.99, max_components: int | None = None
) -> Pca:
    """Return the fewest leading components that explain at least ``explained`` of the variance.

    Each component's sign is fixed so that its largest loading is positive, which makes models
    trained on the same data comparable.
    """
    values = np.asarray(values, dtype=float)
    if not 0.0 < explained <= 1.0:
        raise ValueError("explained must be in (0, 1]")
    mean = values.mean(axis=0)
    _, singular, vt = np.linalg.svd(values - mean, full_matrices=False)
    variance = singular**2 / max(values.shape[0] - 1, 1)
    ratio = variance / variance.sum()
    keep = int(np.searchsorted(np.cumsum(ratio), explained - 1e-12) + 1)
    keep = min(keep, len(ratio) if max_components is None else max_components)
    signs = np.sign(vt[np.arange(len(vt)), np.abs(vt).argmax(axis=1)])
    components = vt * signs[:, None]
    return Pca(mean, components[:keep], variance[:keep], ratio[:keep])
