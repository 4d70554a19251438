"""Context bias: does the distribution of responses depend on the context (Figure 4)?"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import stats

from analysis.coding import codes_of, count_cells, levels_of
from analysis.errors import AnalysisInputError, InsufficientDataError

MAX_ENUMERATED_BLOCK = 5


def context_counts(
    df: pd.DataFrame,
    *,
    context: str,
    response: str = "response",
    labels: Sequence[str] | None = None,
    context_levels: Sequence[str] | None = None,
) -> pd.DataFrame:
    """Count responses per context level, with expected counts and adjusted residuals.

    Parameters
    ----------
    df : DataFrame
        Forced-choice answers.
    context, response : str
        Column names.
    labels : sequence of str, optional
        Response labels in order.
    context_levels : sequence of str, optional
        Context level order.

    Returns
    -------
    DataFrame
        Columns ``context, response, count, n, percent, expected, adjusted_residual``; the
        residuals are NaN for a response no one gave (its expected count is 0).

    Examples
    --------
    >>> df = pd.DataFrame({"ctx": ["a", "a", "b", "b"], "response": ["x", "y", "x", "x"]})
    >>> context_counts(df, context="ctx")["count"].tolist()
    [1, 1, 2, 0]
    """
    c_levels = levels_of(df[context], context_levels)
    r_levels = levels_of(df[response], labels)
    table = count_cells(
        [
            codes_of(df[context], c_levels, column=context),
            codes_of(df[response], r_levels, column=response),
        ],
        [len(c_levels), len(r_levels)],
    ).astype(float)
    expected, residuals = _expected_and_residuals(table)
    index = pd.MultiIndex.from_product([c_levels, r_levels], names=["context", "response"])
    out = index.to_frame(index=False)
    out["count"] = table.ravel().astype(np.int64)
    out["n"] = np.repeat(table.sum(axis=1), len(r_levels)).astype(np.int64)
    out["percent"] = 100.0 * out["count"] / out["n"].where(out["n"] > 0)
    out["expected"] = expected.ravel()
    out["adjusted_residual"] = residuals.ravel()
    return out


def figure4_responses(labels: Sequence[str], ties: Mapping[str, str]) -> list[str]:
    """Return the responses the paper's Figure 4 draws, in its order.

    The paper draws the emotions the situations call for (tot-happy, tot-angry, tot-sad:
    situations 1, 2, 3), not the neutral answers. With the contexts tied to emotions
    (:func:`analysis.definition.context_emotions`) those emotions in the contexts' order;
    otherwise every response except a ``neutral`` one, in the labels' order.

    Parameters
    ----------
    labels : sequence of str
        The response labels in order.
    ties : mapping of str to str
        Context level -> the emotion it calls for (may be empty).

    Returns
    -------
    list of str

    Examples
    --------
    >>> labels = ["neutral", "happy", "sad", "angry"]
    >>> figure4_responses(labels, {"correct": "happy", "same": "angry", "other": "sad"})
    ['happy', 'angry', 'sad']
    >>> figure4_responses(labels, {})
    ['happy', 'sad', 'angry']
    """
    if ties:
        return list(dict.fromkeys(ties.values()))
    emotional = [r for r in labels if r.lower() != "neutral"]
    return emotional or list(labels)


def _expected_and_residuals(table: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    total = table.sum()
    rows = table.sum(axis=1, keepdims=True)
    cols = table.sum(axis=0, keepdims=True)
    expected = rows * cols / total
    variance = expected * (1 - rows / total) * (1 - cols / total)
    residuals = np.full(table.shape, np.nan)
    ok = variance > 0
    residuals[ok] = (table[ok] - expected[ok]) / np.sqrt(variance[ok])
    return expected, residuals


def g_statistic(tables: np.ndarray) -> np.ndarray:
    """Return the likelihood-ratio statistic G = 2 sum O ln(O / E) of two-way tables.

    Parameters
    ----------
    tables : ndarray
        Shape ``(r, c)`` or ``(batch, r, c)`` of counts.

    Returns
    -------
    ndarray or float
        One G per table (0 ln 0 taken as 0).
    """
    t = np.asarray(tables, dtype=float)
    single = t.ndim == 2
    if single:
        t = t[None]
    total = t.sum(axis=(1, 2), keepdims=True)
    expected = t.sum(axis=2, keepdims=True) * t.sum(axis=1, keepdims=True) / total
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(t > 0, t * np.log(t / np.where(expected > 0, expected, 1.0)), 0.0)
    g = 2.0 * terms.sum(axis=(1, 2))
    return g[0] if single else g


def context_tests(
    counts: pd.DataFrame,
    *,
    n_resamples: int = 9999,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Test independence of context and response on the pooled table (descriptive tests).

    Pearson chi-square, G-test, Cramér's V, Cochran's rule and a Monte Carlo p (tables with
    the observed margins drawn by :func:`scipy.stats.random_table`). Responses no one gave
    are left out of the tests.

    Parameters
    ----------
    counts : DataFrame
        Output of :func:`context_counts`.
    n_resamples : int
        Monte Carlo tables.
    rng : numpy.random.Generator

    Returns
    -------
    DataFrame
        Columns ``test, statistic, df, p, note``.

    Raises
    ------
    InsufficientDataError
        When fewer than two context levels or two response labels have answers.
    """
    wide = counts.pivot(index="context", columns="response", values="count")
    table = wide.to_numpy(dtype=np.int64)
    table = table[table.sum(axis=1) > 0][:, table.sum(axis=0) > 0]
    if table.shape[0] < 2 or table.shape[1] < 2:
        raise InsufficientDataError(
            f"the answers so far cover {table.shape[0]} context level(s) and "
            f"{table.shape[1]} response label(s); the test needs at least two of each"
        )
    n_total = table.sum()
    pearson = stats.chi2_contingency(table, correction=False)
    g = stats.chi2_contingency(table, correction=False, lambda_="log-likelihood")
    v = stats.contingency.association(table, method="cramer", correction=False)
    monte = stats.chi2_contingency(
        table, correction=False, method=stats.MonteCarloMethod(n_resamples=n_resamples, rng=rng)
    )
    expected = pearson.expected_freq
    share5 = float((expected >= 5).mean())
    cochran_ok = share5 >= 0.8 and bool((expected >= 1).all())
    dof = int(pearson.dof)
    rows = [
        (
            "Pearson chi-square",
            pearson.statistic,
            dof,
            pearson.pvalue,
            f"N = {int(n_total)}; pooled answers, descriptive (answers are clustered)",
        ),
        ("G-test (likelihood ratio)", g.statistic, dof, g.pvalue, "pooled, descriptive"),
        ("Cramer's V", v, np.nan, np.nan, "effect size"),
        (
            "Monte Carlo chi-square",
            monte.statistic,
            np.nan,
            monte.pvalue,
            f"B = {n_resamples} tables with the observed margins",
        ),
        (
            "Cochran's rule",
            share5,
            np.nan,
            np.nan,
            ("met" if cochran_ok else "not met: use the Monte Carlo or permutation p")
            + f" ({share5:.0%} of expected counts >= 5, min {expected.min():.2f})",
        ),
    ]
    return pd.DataFrame(rows, columns=["test", "statistic", "df", "p", "note"])


def stratified_permutation_g(
    df: pd.DataFrame,
    *,
    context: str,
    strata: Sequence[str],
    response: str = "response",
    labels: Sequence[str] | None = None,
    context_levels: Sequence[str] | None = None,
    n_permutations: int = 9999,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Permutation test of context bias that shuffles context labels within strata.

    The context labels are permuted within each stratum (participant x stimulus), so that
    the test respects the repeated-measures design; the statistic is G of the context x
    response table; p = (1 + #(G* >= G)) / (B + 1). Strata of up to five answers are
    grouped by content and their permutations drawn as multinomial counts, which gives the
    same null distribution as shuffling row by row at a cost that does not grow with the
    number of answers.

    Parameters
    ----------
    df : DataFrame
        Forced-choice answers.
    context : str
        Context column.
    strata : sequence of str
        Columns whose combinations form the strata, e.g. participant, audio, visual.
    response : str
        Response column.
    labels, context_levels : sequence of str, optional
        Level orders.
    n_permutations : int
        Number of permutations B.
    rng : numpy.random.Generator

    Returns
    -------
    DataFrame
        One row: ``test, statistic, df, p, note``.

    Examples
    --------
    >>> df = pd.DataFrame({"p": [1, 1, 2, 2], "c": ["x", "y", "x", "y"],
    ...                    "response": ["a", "b", "a", "b"]})
    >>> res = stratified_permutation_g(df, context="c", strata=["p"], n_permutations=99,
    ...                                rng=np.random.default_rng(1))
    >>> round(float(res.loc[0, "p"]), 2)
    0.54
    """
    missing = [c for c in [context, response, *strata] if c not in df.columns]
    if missing:
        raise AnalysisInputError(f"permutation test: no column(s) {missing} in the answers")
    c_levels = levels_of(df[context], context_levels)
    r_levels = levels_of(df[response], labels)
    # Codes in the smallest type that holds them: as int64, these arrays and their sorted
    # copies were 50 MB of the report's peak for a million answers.
    code_type = np.int16 if max(len(c_levels), len(r_levels)) < 2**15 else np.int64
    c = codes_of(df[context], c_levels, column=context).astype(code_type)
    r = codes_of(df[response], r_levels, column=response).astype(code_type)
    block = df.groupby(list(strata), sort=False, observed=True).ngroup().to_numpy()
    block = block.astype(np.int32) if len(block) < 2**31 else block
    shape = (len(c_levels), len(r_levels))
    observed = g_statistic(count_cells([c, r], shape))
    null = _permuted_g(c, r, block, shape, n_permutations, rng)
    p = (1 + int(np.sum(null >= observed - 1e-9 * max(1.0, observed)))) / (n_permutations + 1)
    return pd.DataFrame(
        [
            {
                "test": "Stratified permutation G (primary)",
                "statistic": observed,
                "df": np.nan,
                "p": p,
                "note": f"B = {n_permutations}; context shuffled within {' x '.join(strata)}",
            }
        ]
    )


def _permuted_g(
    c: np.ndarray,
    r: np.ndarray,
    block: np.ndarray,
    shape: tuple[int, int],
    n_permutations: int,
    rng: np.random.Generator,
) -> np.ndarray:
    n_cells = shape[0] * shape[1]
    order = np.lexsort((r, c, block))
    c, r, block = c[order], r[order], block[order]
    sizes = np.bincount(block)
    row_size = sizes[block]
    tables = np.zeros((n_permutations, n_cells), dtype=np.float64)
    for size in np.unique(sizes[sizes > 0]):
        rows = row_size == size
        if size <= MAX_ENUMERATED_BLOCK and float(n_cells) ** size < 2.0**62:
            tables += _enumerated_tables(c[rows], r[rows], int(size), shape, n_permutations, rng)
        else:
            tables += _shuffled_tables(c[rows], r[rows], block[rows], shape, n_permutations, rng)
    return g_statistic(tables.reshape(n_permutations, *shape))


def _enumerated_tables(
    c: np.ndarray,
    r: np.ndarray,
    size: int,
    shape: tuple[int, int],
    n_permutations: int,
    rng: np.random.Generator,
) -> np.ndarray:
    n_cells = shape[0] * shape[1]
    cs, rs = c.reshape(-1, size), r.reshape(-1, size)
    pair = cs.astype(np.int64) * shape[1] + rs
    keys = np.zeros(len(pair), dtype=np.int64)
    for j in range(size):
        keys = keys * n_cells + pair[:, j]
    _, first, n_of_type = np.unique(keys, return_index=True, return_counts=True)
    c_t, r_t = cs[first], rs[first]
    perms = np.array(list(itertools.permutations(range(size))))
    contrib = np.zeros((len(first), len(perms), n_cells))
    for p, perm in enumerate(perms):
        cells = c_t[:, perm].astype(np.int64) * shape[1] + r_t
        for j in range(size):
            np.add.at(contrib[:, p, :], (np.arange(len(first)), cells[:, j]), 1.0)
    pvals = np.full(len(perms), 1.0 / len(perms))
    out = np.empty((n_permutations, n_cells))
    batch = max(1, 2_000_000 // max(1, len(first) * len(perms)))
    for start in range(0, n_permutations, batch):
        stop = min(n_permutations, start + batch)
        draws = rng.multinomial(n_of_type, pvals, size=(stop - start, len(first)))
        out[start:stop] = np.einsum("btp,tpk->bk", draws, contrib)
    return out


def _shuffled_tables(
    c: np.ndarray,
    r: np.ndarray,
    block: np.ndarray,
    shape: tuple[int, int],
    n_permutations: int,
    rng: np.random.Generator,
) -> np.ndarray:
    out = np.empty((n_permutations, shape[0] * shape[1]))
    for b in range(n_permutations):
        shuffled = c[np.lexsort((rng.random(len(c)), block))]
        out[b] = count_cells([shuffled, r], shape).ravel()
    return out


def context_by_cell(
    df: pd.DataFrame,
    *,
    context: str,
    audio: str,
    visual: str,
    response: str = "response",
    participant: str = "participant",
    labels: Sequence[str] | None = None,
    context_levels: Sequence[str] | None = None,
    n_permutations: int = 9999,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Screen each audio-visual stimulus for context bias (exploratory).

    Per stimulus, G of the context x response table with a permutation p that shuffles
    context within participant; Benjamini-Hochberg FDR over the stimuli. With a few
    answers per cell these tables are sparse: read the result as a screen, not a test.

    Parameters
    ----------
    df : DataFrame
        Forced-choice answers.
    context, audio, visual, response, participant : str
        Column names.
    labels, context_levels : sequence of str, optional
    n_permutations : int
    rng : numpy.random.Generator

    Returns
    -------
    DataFrame
        Columns ``audio, visual, answers, G, p, p_fdr``.
    """
    from analysis.multiple import adjust_p

    labels = levels_of(df[response], labels)
    rows = []
    for (a, v), cell in df.groupby([audio, visual], observed=True, sort=True):
        res = stratified_permutation_g(
            cell,
            context=context,
            strata=[participant],
            response=response,
            labels=labels,
            context_levels=context_levels,
            n_permutations=n_permutations,
            rng=rng,
        ).iloc[0]
        rows.append(
            {"audio": a, "visual": v, "answers": len(cell), "G": res["statistic"], "p": res["p"]}
        )
    out = pd.DataFrame(rows, columns=["audio", "visual", "answers", "G", "p"])
    out["p_fdr"] = adjust_p(out["p"], method="fdr_bh")
    return out
