"""A GEE on factor covariates, fitted from per-cluster sums instead of one row per answer.

The report's GEEs (channel following: a logit on audio, visual and context; mean D: an
intercept-only Gaussian model) have covariates that are factors, so every answer falls in one
of a few dozen covariate *patterns*. With an exchangeable working correlation the estimating
equations, the correlation's moment estimate and the bias-reduced (Mancl-DeRouen) sandwich
need, per cluster and pattern, only the number of answers and the sums of y and y squared:
statsmodels' GEE on the same answers keeps the n x p design, a copy per cluster and a GLM
scratch array of its size (about 170 MB for 680,000 answers); this keeps the cells, a few MB.

The iteration is statsmodels' own (``GEE.fit`` of 0.15: a Fisher-scoring step, then the
working correlation re-estimated, stop when the score's norm is below ``ctol`` after at least
one correlation update; scale and correlation estimated with ``ddof = p``), so the estimates
and standard errors agree with ``statsmodels.api.GEE(..., cov_struct=Exchangeable())
.fit(cov_type="bias_reduced")`` to rounding (tests/analysis/test_gee.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse, stats

from analysis.errors import InsufficientDataError

FAMILIES = ("binomial", "gaussian")
MAX_ITERATIONS = 60  # statsmodels' GEE.fit defaults
CTOL = 1e-6
# A fitted probability this close to 0 or 1 means the logit's estimates run to infinity.
SEPARATION_EPS = 1e-8


@dataclass(frozen=True)
class Cells:
    """Answers summed per (cluster, pattern) cell, as clusters x patterns sparse matrices of
    the answer count ``n``, the sum of y ``sy`` and of y squared ``syy`` (one sparsity
    pattern): every sum the fit needs is one of these times a vector of the patterns."""

    n: sparse.csr_matrix
    sy: sparse.csr_matrix
    syy: sparse.csr_matrix

    @property
    def n_clusters(self) -> int:
        """The number of clusters (rows)."""
        return self.n.shape[0]

    @property
    def pattern_n(self) -> np.ndarray:
        """The number of answers of each pattern."""
        return np.asarray(self.n.sum(axis=0)).reshape(-1)

    @property
    def pattern_sy(self) -> np.ndarray:
        """The sum of y over each pattern's answers."""
        return np.asarray(self.sy.sum(axis=0)).reshape(-1)


@dataclass(frozen=True)
class GeeFit:
    """Estimates, bias-reduced standard errors and how the fit went."""

    params: np.ndarray
    bse: np.ndarray
    dep_param: float  # the exchangeable working correlation
    iterations: int
    converged: bool

    @property
    def z(self) -> np.ndarray:
        """Wald statistics, estimate / SE."""
        return self.params / self.bse

    @property
    def p(self) -> np.ndarray:
        """Two-sided normal p-values of the Wald statistics (statsmodels' ``use_t=False``)."""
        return 2 * stats.norm.sf(np.abs(self.z))


def cells_of(y: np.ndarray, pattern: np.ndarray, cluster: np.ndarray) -> Cells:
    """Sum the answers per (cluster, pattern) cell.

    Parameters
    ----------
    y : ndarray
        The outcome of each answer (no missing values).
    pattern, cluster : ndarray
        Integer codes from 0 of each answer's covariate pattern and cluster.
    """
    n_patterns = int(np.max(pattern)) + 1
    n_clusters = int(np.max(cluster)) + 1
    key = np.asarray(cluster, dtype=np.int64) * n_patterns + pattern
    order = np.argsort(key, kind="stable")
    key = key[order]
    starts = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
    y = np.asarray(y, dtype=float)[order]
    del order
    cell_cluster = key[starts] // n_patterns
    indices = (key[starts] % n_patterns).astype(np.int32)
    indptr = np.searchsorted(cell_cluster, np.arange(n_clusters + 1)).astype(np.int32)
    counts = np.diff(np.append(starts, len(key))).astype(float)
    shape = (n_clusters, n_patterns)

    def matrix(values: np.ndarray) -> sparse.csr_matrix:
        return sparse.csr_matrix((values, indices, indptr), shape=shape)

    return Cells(
        n=matrix(counts),
        sy=matrix(np.add.reduceat(y, starts)),
        syy=matrix(np.add.reduceat(y * y, starts)),
    )


def _mean(family: str, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the mean, d mean / d eta and the standard deviation of the variance function."""
    if family == "gaussian":
        mu = eta.copy()
        return mu, np.ones_like(eta), np.ones_like(eta)
    mu = 1 / (1 + np.exp(-eta))
    variance = mu * (1 - mu)
    return mu, variance, np.sqrt(variance)


def _independence_fit(cells: Cells, design: np.ndarray, family: str) -> np.ndarray:
    """Return the independence GLM's estimates (the GEE's start, as statsmodels starts).

    Iteratively reweighted least squares on the pattern totals, which is the GLM on every
    answer when the covariates are the patterns'.
    """
    n = cells.pattern_n
    ybar = cells.pattern_sy / n
    if family == "gaussian":
        eta = ybar
    else:  # statsmodels' start for the binomial, (y + 1/2) / 2, averaged over the pattern
        start = (ybar + 0.5) / 2
        eta = np.log(start / (1 - start))
    params = np.linalg.lstsq(design, eta, rcond=None)[0]
    for _ in range(100):
        mu, deriv, sd = _mean(family, design @ params)
        weight = n * deriv**2 / sd**2
        working = design @ params + (ybar - mu) / deriv
        xtw = design.T * weight
        new = np.linalg.solve(xtw @ design, xtw @ working)
        step = np.max(np.abs(new - params))
        params = new
        if step < 1e-12 * max(1.0, np.max(np.abs(params))):
            break
    return params


def _cluster_sums(cells: Cells, design: np.ndarray, family: str, params: np.ndarray) -> dict:
    """Per-cluster sums of the Pearson residuals and of the mean derivatives at ``params``.

    Each is a cells matrix times a vector (or matrix) of the patterns: nothing per answer.
    """
    mu, deriv, sd = _mean(family, design @ params)
    return {
        "size": np.asarray(cells.n.sum(axis=1)).reshape(-1),
        # sum of (y - mu) / sd
        "pearson": cells.sy @ (1 / sd) - cells.n @ (mu / sd),
        # sum of ((y - mu) / sd)^2
        "squares": cells.syy @ (1 / sd**2) - cells.sy @ (2 * mu / sd**2) + cells.n @ (mu / sd) ** 2,
        # sum of D / sd (D = x d mu/d eta) and of D (y - mu) / sd^2, clusters x p
        "d_sd": cells.n @ (design * (deriv / sd)[:, None]),
        "d_resid": cells.sy @ (design * (deriv / sd**2)[:, None])
        - cells.n @ (design * (deriv * mu / sd**2)[:, None]),
        # pattern weights of sum of D D' / sd^2
        "dd_weight": (deriv / sd) ** 2,
    }


def _dep_param(sums: dict, n_params: int) -> float:
    """Return the exchangeable correlation's moment estimate (statsmodels' Exchangeable)."""
    nobs = sums["size"].sum()
    scale = sums["squares"].sum() / (nobs - n_params)
    pairs_products = ((sums["pearson"] ** 2 - sums["squares"]) / 2).sum() / scale
    n_pairs = (sums["size"] * (sums["size"] - 1) / 2).sum()
    return float(pairs_products / (n_pairs - n_params))


def _score_and_information(
    cells: Cells, design: np.ndarray, sums: dict, dep: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the per-cluster scores U_i (clusters x p), their sum, the information B and the
    per-cluster weight c_i of the exchangeable inverse."""
    # R^-1 = I / (1 - r) - c J with c = r / ((1 - r) (1 + r (k - 1))) for a cluster of k.
    c = dep / (1 - dep) / (1 + dep * (sums["size"] - 1))
    scores = sums["d_resid"] / (1 - dep) - (c * sums["pearson"])[:, None] * sums["d_sd"]
    information = (design.T * (cells.pattern_n * sums["dd_weight"])) @ design / (1 - dep) - (
        sums["d_sd"].T * c
    ) @ sums["d_sd"]
    return scores, scores.sum(axis=0), information, c


def _bias_reduced_cov(
    cells: Cells, design: np.ndarray, sums: dict, dep: float, chunk: int = 4096
) -> np.ndarray:
    """Return Mancl and DeRouen's bias-reduced sandwich covariance.

    statsmodels' form is B^-1 [sum_i D_i' V_i^-1 (I - H_i)^-1 r_i (...)'] B^-1 with the
    cluster's leverage H_i = D_i B^-1 D_i' V_i^-1; by Woodbury's identity the bracketed score
    is B (B - B_i)^-1 U_i, so the covariance is sum_i v_i v_i' with v_i = (B - B_i)^-1 U_i,
    where B_i = D_i' V_i^-1 D_i, and no cluster's n_i x n_i matrix is formed.
    """
    scores, _, information, c = _score_and_information(cells, design, sums, dep)
    weighted = cells.n @ sparse.diags(sums["dd_weight"])  # clusters x patterns, csr
    n_params = design.shape[1]
    cov = np.zeros((n_params, n_params))
    for start in range(0, cells.n_clusters, chunk):
        stop = min(start + chunk, cells.n_clusters)
        own = weighted[start:stop].toarray()
        d_sd = sums["d_sd"][start:stop]
        b_i = np.einsum("kp,pa,pb->kab", own, design, design) / (1 - dep)
        b_i -= c[start:stop, None, None] * d_sd[:, :, None] * d_sd[:, None, :]
        v = np.linalg.solve(information - b_i, scores[start:stop, :, None])[:, :, 0]
        cov += v.T @ v
    return cov


def fit(
    y: np.ndarray,
    pattern: np.ndarray,
    cluster: np.ndarray,
    design: np.ndarray,
    family: str,
) -> GeeFit:
    """Fit a GEE with an exchangeable working correlation and bias-reduced standard errors.

    Parameters
    ----------
    y : ndarray
        The outcome of each answer (0/1 for the binomial).
    pattern : ndarray
        Each answer's covariate pattern, an integer code from 0: row ``pattern`` of
        ``design`` is the answer's covariates.
    cluster : ndarray
        Each answer's cluster (participant), an integer code from 0.
    design : ndarray
        Patterns x parameters.
    family : str
        ``binomial`` (logit link) or ``gaussian`` (identity link).

    Returns
    -------
    GeeFit

    Raises
    ------
    InsufficientDataError
        When the design is rank deficient, the logit is separated (a fitted probability of
        0 or 1) or a standard error is not finite: the estimates would not be usable.
    """
    if family not in FAMILIES:
        raise ValueError(f"GEE family {family!r}: expected one of {', '.join(FAMILIES)}")
    design = np.asarray(design, dtype=float)
    n_params = design.shape[1]
    if np.linalg.matrix_rank(design) < n_params:
        raise InsufficientDataError(
            f"the {n_params} terms cannot all be estimated from the {len(design)} "
            "combinations of levels present (rank-deficient design)"
        )
    cells = cells_of(y, pattern, cluster)
    params = _independence_fit(cells, design, family)
    if family == "binomial":
        mu = _mean(family, design @ params)[0]
        if np.any((mu < SEPARATION_EPS) | (mu > 1 - SEPARATION_EPS)):
            raise InsufficientDataError(
                "perfect separation: a fitted probability is 0 or 1, so the logit has no "
                "finite estimates"
            )
    dep, norm, assoc_updates, iterations = 0.0, -1.0, 0, 0
    sums = _cluster_sums(cells, design, family, params)
    for iterations in range(1, MAX_ITERATIONS + 1):  # noqa: B007 (returned below)
        _, score, information, _ = _score_and_information(cells, design, sums, dep)
        try:
            params = params + np.linalg.solve(information, score)
        except np.linalg.LinAlgError:
            params = params + np.linalg.pinv(information) @ score
        sums = _cluster_sums(cells, design, family, params)
        norm = float(np.sqrt(np.sum(score**2)))
        if norm < CTOL and assoc_updates > 0:
            break
        dep = _dep_param(sums, n_params)
        assoc_updates += 1
    with np.errstate(invalid="ignore"):
        cov = _bias_reduced_cov(cells, design, sums, dep)
        bse = np.sqrt(np.diag(cov))
    if not np.all(np.isfinite(bse)) or not np.all(np.isfinite(params)):
        raise InsufficientDataError("standard errors not finite")
    return GeeFit(
        params=params, bse=bse, dep_param=dep, iterations=iterations, converged=norm < CTOL
    )
