"""Incongruent stimuli: do answers follow the face, the voice or neither (section 3)?"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy import stats

from analysis import gee
from analysis.coding import same_text, text_of
from analysis.errors import InsufficientDataError
from analysis.multiple import adjust_p

EXACT_MAX_PARTICIPANTS = 16


def incongruent_answers(df: pd.DataFrame, *, audio: str, visual: str) -> pd.DataFrame:
    """Keep the answers to incongruent stimuli and mark which channel each follows.

    Parameters
    ----------
    df : DataFrame
    audio, visual : str
        Factor columns.

    Returns
    -------
    DataFrame
        The incongruent rows with added 0/1 columns ``follow_visual``, ``follow_audio``,
        ``follow_neither`` and ``score`` (+1 face, -1 voice, 0 neither).
    """
    # Compared as text (a missing value spelt "nan"), on category codes: no string per answer.
    a, v = text_of(df[audio]), text_of(df[visual])
    incongruent = ~same_text(a, v).to_numpy()
    inc = df.loc[incongruent].copy()
    resp = text_of(inc["response"])
    # 0/1 and -1/0/1 in a byte each: with a million answers, int64 took 22 MB here.
    inc["follow_visual"] = same_text(resp, v.loc[incongruent]).to_numpy().astype(np.int8)
    inc["follow_audio"] = same_text(resp, a.loc[incongruent]).to_numpy().astype(np.int8)
    inc["follow_neither"] = 1 - inc["follow_visual"] - inc["follow_audio"]
    inc["score"] = inc["follow_visual"] - inc["follow_audio"]
    return inc


def following_by_participant(
    inc: pd.DataFrame,
    *,
    participant: str = "participant",
    audio: str = "audio",
    visual: str = "visual",
) -> pd.DataFrame:
    """Compute pV, pA, pO and D = pV - pA per participant and incongruent pair.

    Parameters
    ----------
    inc : DataFrame
        Output of :func:`incongruent_answers`.
    participant, audio, visual : str
        Column names.

    Returns
    -------
    DataFrame
        Columns ``audio, visual, participant, n, pV, pA, pO, D``.
    """
    grouped = inc.groupby([audio, visual, participant], observed=True, sort=True)
    out = grouped[["follow_visual", "follow_audio", "follow_neither"]].mean()
    out.columns = ["pV", "pA", "pO"]
    out.insert(0, "n", grouped.size())
    out["D"] = out["pV"] - out["pA"]
    out = out.reset_index()
    return out.rename(columns={audio: "audio", visual: "visual"})


def sign_flip_test(
    x: np.ndarray, *, n_resamples: int = 9999, rng: np.random.Generator
) -> tuple[float, str]:
    """Test mean(x) = 0 by flipping signs: exact up to 16 values, Monte Carlo beyond.

    Parameters
    ----------
    x : ndarray
        One value per participant.
    n_resamples : int
        Monte Carlo resamples when the exact enumeration is too large.
    rng : numpy.random.Generator

    Returns
    -------
    p : float
        Two-sided p = share of sign patterns with abs(mean) >= the observed one.
    method : str
        ``exact (2^n)`` or ``Monte Carlo (B)``.

    Examples
    --------
    >>> sign_flip_test(np.array([1.0, 2.0, 3.0]), rng=np.random.default_rng(0))
    (0.25, 'exact (2^3)')
    """
    x = np.asarray(x, dtype=float)
    x = x[~np.isnan(x)]
    n = len(x)
    if n == 0:
        return float("nan"), "no participants"
    observed = abs(x.mean())
    tolerance = 1e-12 * max(1.0, observed)
    if n <= EXACT_MAX_PARTICIPANTS:
        signs = 1 - 2 * ((np.arange(2**n)[:, None] >> np.arange(n)) & 1)
        means = np.abs(signs @ x) / n
        return float(np.mean(means >= observed - tolerance)), f"exact (2^{n})"
    # Values repeat (D takes few values per pair), so flipping the signs of the n_v copies of
    # a value v adds v (2 k_v - n_v) with k_v ~ Binomial(n_v, 1/2): the same null
    # distribution as flipping each sign, at a cost that does not grow with n.
    values, copies = np.unique(x, return_counts=True)
    hits = 0
    for start in range(0, n_resamples, 10000):
        size = min(10000, n_resamples - start)
        kept = rng.binomial(copies, 0.5, size=(size, len(values)))
        hits += int(np.sum(np.abs((2 * kept - copies) @ values) / n >= observed - tolerance))
    return (1 + hits) / (n_resamples + 1), f"Monte Carlo ({n_resamples})"


def _bootstrap_mean_ci(
    x: np.ndarray, n_bootstrap: int, rng: np.random.Generator
) -> tuple[float, float]:
    if len(x) < 2 or n_bootstrap == 0:
        return float("nan"), float("nan")
    # Resampling n values with replacement draws multinomial counts of the distinct values:
    # the same bootstrap distribution as drawing indices, at a cost independent of n.
    values, copies = np.unique(x, return_counts=True)
    means = np.empty(n_bootstrap)
    for start in range(0, n_bootstrap, 10000):
        stop = min(n_bootstrap, start + 10000)
        drawn = rng.multinomial(len(x), copies / len(x), size=stop - start)
        means[start:stop] = drawn @ values / len(x)
    low, high = np.percentile(means, [2.5, 97.5])
    return float(low), float(high)


def _t_interval(x: np.ndarray) -> tuple[float, float]:
    if len(x) < 2:
        return float("nan"), float("nan")
    sem = x.std(ddof=1) / np.sqrt(len(x))
    if sem == 0:
        return float(x.mean()), float(x.mean())
    low, high = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=sem)
    return float(low), float(high)


def following_table(
    inc: pd.DataFrame,
    by_participant: pd.DataFrame,
    *,
    participant: str = "participant",
    n_resamples: int = 9999,
    n_bootstrap: int = 9999,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Summarise channel following per incongruent pair, pooled, and as a GEE model row.

    Per pair: pooled pV, pA, pO over answers; D = pV - pA as the mean over participants
    with a t interval (df = n - 1) and a participant-bootstrap interval; a sign-flip p
    (the participant is the unit) and Holm's p over the pairs. The ``all incongruent`` row
    pools the pairs within participant; the ``GEE model`` row estimates mean D from all
    incongruent answers with an intercept-only GEE clustered by participant and
    bias-reduced (Mancl-DeRouen) standard errors.

    Parameters
    ----------
    inc : DataFrame
        Output of :func:`incongruent_answers`.
    by_participant : DataFrame
        Output of :func:`following_by_participant`.
    participant : str
    n_resamples, n_bootstrap : int
        Monte Carlo sign flips (when more than 16 participants) and bootstrap resamples.
    rng : numpy.random.Generator

    Returns
    -------
    DataFrame
        Columns ``row, audio, visual, answers, participants, pV, pA, pO, D, D_t_low,
        D_t_high, D_boot_low, D_boot_high, p, method, p_holm``.
    """
    if inc.empty:
        raise InsufficientDataError("channel following: no answers to incongruent stimuli")
    rows = []
    for (a, v), part in by_participant.groupby(["audio", "visual"], observed=True, sort=True):
        answers = part["n"].sum()
        pooled = part[["pV", "pA", "pO"]].multiply(part["n"], axis=0).sum() / answers
        rows.append(
            _following_row(
                "pair",
                a,
                v,
                int(answers),
                pooled,
                part["D"].to_numpy(),
                n_resamples,
                n_bootstrap,
                rng,
            )
        )
    per_person = inc.groupby(participant, observed=True)[
        ["follow_visual", "follow_audio", "follow_neither"]
    ].mean()
    d_all = (per_person["follow_visual"] - per_person["follow_audio"]).to_numpy()
    pooled_all = pd.Series(
        {
            "pV": inc["follow_visual"].mean(),
            "pA": inc["follow_audio"].mean(),
            "pO": inc["follow_neither"].mean(),
        }
    )
    out = pd.DataFrame(rows)
    out["p_holm"] = adjust_p(out["p"], method="holm")
    pooled_row = _following_row(
        "all incongruent", "", "", len(inc), pooled_all, d_all, n_resamples, n_bootstrap, rng
    )
    model_row = dict(pooled_row, row="GEE model", **gee_mean_score(inc, participant=participant))
    return pd.concat([out, pd.DataFrame([pooled_row, model_row])], ignore_index=True)


def _following_row(
    kind: str,
    a: str,
    v: str,
    answers: int,
    pooled: pd.Series,
    d: np.ndarray,
    n_resamples: int,
    n_bootstrap: int,
    rng: np.random.Generator,
) -> dict:
    t_low, t_high = _t_interval(d)
    b_low, b_high = _bootstrap_mean_ci(d, n_bootstrap, rng)
    p, method = sign_flip_test(d, n_resamples=n_resamples, rng=rng)
    return {
        "row": kind,
        "audio": a,
        "visual": v,
        "answers": answers,
        "participants": len(d),
        "pV": pooled["pV"],
        "pA": pooled["pA"],
        "pO": pooled["pO"],
        "D": float(d.mean()),
        "D_t_low": t_low,
        "D_t_high": t_high,
        "D_boot_low": b_low,
        "D_boot_high": b_high,
        "p": p,
        "method": method,
    }


def _fit_gee(
    outcome: str, factors: list[str], inc: pd.DataFrame, participant: str, family: str
) -> tuple[list[str], gee.GeeFit, str]:
    """Fit a GEE of ``outcome`` on treatment-coded ``factors``; refuse
    (InsufficientDataError) a fit that the answers cannot support.

    Returns the term names, the fit and a note (the iteration limit reached, else empty).
    A rank-deficient design, a separated logit or a standard error that is not finite
    means the estimates are not usable: with a few answers per level this is what happens,
    so it is reported as not computed rather than printed.
    """
    n_clusters = inc[participant].nunique()
    if inc[participant].value_counts().max() < 2:
        raise InsufficientDataError(
            f"each of the {n_clusters} participants has one answer here: the GEE's "
            "within-participant correlation is undefined"
        )
    y, pattern, design, names, cluster = _design(inc, outcome, factors, participant)
    try:
        result = gee.fit(y, pattern, cluster, design, family)
    except InsufficientDataError as exc:
        raise InsufficientDataError(
            f"the GEE is degenerate on these {len(inc)} answers of {n_clusters} participants "
            f"({exc})"
        ) from exc
    note = "" if result.converged else "Iteration limit reached prior to convergence"
    return names, result, note


def _design(
    data: pd.DataFrame, outcome: str, factors: list[str], participant: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str], np.ndarray]:
    """Return the outcome, each answer's covariate pattern, the patterns' design, the term
    names and each answer's cluster, as ``outcome ~ C(f) + ...`` would code them.

    As patsy codes them: rows with a missing value dropped, treatment coding against each
    factor's first level (its first category, else the first in sorted order), columns
    ``Intercept`` and ``C(f)[T.level]``; but one design row per combination of levels
    present, not per answer (:mod:`analysis.gee` fits from per-cluster sums).
    """
    coded: list[tuple[np.ndarray, int]] = []
    names = ["Intercept"]
    for factor in factors:
        values = data[factor]
        if isinstance(values.dtype, pd.CategoricalDtype):
            levels, code = list(values.cat.categories), values.cat.codes.to_numpy()
        else:
            text = values.astype(str).to_numpy()
            levels, inverse = np.unique(text, return_inverse=True)
            code = np.where(values.isna().to_numpy(), -1, inverse.reshape(-1))
        coded.append((code, len(levels)))
        names += [f"C({factor})[T.{level}]" for level in levels[1:]]
    complete = data[outcome].notna().to_numpy().copy()
    for code, _ in coded:
        complete &= code >= 0
    key = np.zeros(int(complete.sum()), dtype=np.int64)
    for code, n_levels in coded:
        key = key * n_levels + code[complete]
    combos, pattern = np.unique(key, return_inverse=True)
    design = np.zeros((len(combos), len(names)))
    design[:, 0] = 1.0
    first = len(names)  # decode the key from its last factor: the columns run backwards
    for _code, n_levels in reversed(coded):
        first -= n_levels - 1
        level = combos % n_levels
        combos = combos // n_levels
        rows = np.flatnonzero(level > 0)
        design[rows, first + level[rows] - 1] = 1.0
    y = data[outcome].to_numpy(float)[complete]
    # Factorized as a column (a categorical's codes), not as 680,000 objects.
    cluster = pd.factorize(data[participant])[0][complete]
    cluster = pd.factorize(cluster)[0]  # from 0, without the clusters of incomplete rows
    return y, pattern.reshape(-1), design, names, cluster


def gee_mean_score(inc: pd.DataFrame, *, participant: str = "participant") -> dict:
    """Estimate mean D (face minus voice) with an intercept-only GEE, bias-reduced SEs.

    Parameters
    ----------
    inc : DataFrame
        Output of :func:`incongruent_answers`.
    participant : str

    Returns
    -------
    dict
        ``D, D_t_low, D_t_high`` (Wald 95 % interval), ``D_boot_low``/``high`` NaN, ``p``,
        ``method``; when the GEE cannot be fitted, D is the plain mean, the rest NaN and
        ``method`` says why, starting with ``GEE not fitted:``.
    """
    data = inc[[participant, "score"]].rename(columns={participant: "cluster"})
    unfitted = {
        "D": float(data["score"].mean()),
        "D_t_low": np.nan,
        "D_t_high": np.nan,
        "D_boot_low": np.nan,
        "D_boot_high": np.nan,
        "p": np.nan,
    }
    if data["cluster"].nunique() < 2:
        return unfitted | {"method": "GEE not fitted: it needs at least two participants"}
    if data["score"].nunique() < 2:
        return unfitted | {"method": "GEE not fitted: every answer has the same score"}
    try:
        _, result, note = _fit_gee("score", [], data, "cluster", "gaussian")
    except InsufficientDataError as exc:
        return unfitted | {"method": f"GEE not fitted: {exc}"}
    estimate, se = float(result.params[0]), float(result.bse[0])
    return {
        "D": estimate,
        "D_t_low": estimate - 1.959964 * se,
        "D_t_high": estimate + 1.959964 * se,
        "D_boot_low": np.nan,
        "D_boot_high": np.nan,
        "p": float(result.p[0]),
        "method": "GEE, exchangeable, bias-reduced SE" + (f" ({note})" if note else ""),
    }


def following_gee(
    inc: pd.DataFrame, *, participant: str, audio: str, visual: str, context: str | None = None
) -> pd.DataFrame:
    """Fit the clustered logit of following the face on incongruent answers.

    ``follow_visual ~ C(context) + C(audio) + C(visual)``, binomial GEE, exchangeable working
    correlation, clusters = participants, bias-reduced (Mancl-DeRouen) covariance.

    Parameters
    ----------
    inc : DataFrame
        Output of :func:`incongruent_answers`.
    participant, audio, visual : str
    context : str, optional

    Returns
    -------
    DataFrame
        Columns ``term, estimate, se, z, p, odds_ratio, note``.

    Raises
    ------
    InsufficientDataError
        With one participant, when every answer follows (or none follows) the face, or
        when the fit fails on these answers.
    """
    names = {participant: "cluster", audio: "a", visual: "v"}
    factors = ["a", "v"]
    if context is not None:
        names[context] = "ctx"
        factors.insert(0, "ctx")
    data = inc[[*names, "follow_visual"]].rename(columns=names)
    for col in ("a", "v", "ctx"):
        # Keep the declared level order, so that the first level is the reference.
        if col in data and isinstance(data[col].dtype, pd.CategoricalDtype):
            data[col] = data[col].cat.remove_unused_categories()
        elif col in data:
            data[col] = data[col].astype(str)
    if data["cluster"].nunique() < 2:
        raise InsufficientDataError(
            "the GEE needs at least two participants (clusters); the answers so far come from one"
        )
    if data["follow_visual"].nunique() < 2:
        raise InsufficientDataError(
            "every incongruent answer so far "
            + ("follows" if data["follow_visual"].iloc[0] else "does not follow")
            + " the face: the logit has no finite estimate"
        )
    names, result, note = _fit_gee("follow_visual", factors, data, "cluster", "binomial")
    out = pd.DataFrame(
        {"term": names, "estimate": result.params, "se": result.bse, "z": result.z, "p": result.p}
    )
    out["odds_ratio"] = np.exp(out["estimate"])
    out["term"] = (
        out["term"]
        .str.replace("C(ctx)", context or "context", regex=False)
        .str.replace("C(a)", audio, regex=False)
        .str.replace("C(v)", visual, regex=False)
    )
    out["note"] = note
    return out


def following_intervals(by_participant: pd.DataFrame) -> pd.DataFrame:
    """Return participant means of pV, pA, pO per pair with 95 % t intervals (for plots).

    Parameters
    ----------
    by_participant : DataFrame
        Output of :func:`following_by_participant`.

    Returns
    -------
    DataFrame
        Columns ``audio, visual, measure, mean, ci_low, ci_high``.
    """
    rows = []
    for (a, v), part in by_participant.groupby(["audio", "visual"], observed=True, sort=True):
        for measure in ("pV", "pA", "pO"):
            values = part[measure].to_numpy(dtype=float)
            low, high = _t_interval(values)
            rows.append(
                {
                    "audio": a,
                    "visual": v,
                    "measure": measure,
                    "mean": float(values.mean()),
                    "ci_low": low,
                    "ci_high": high,
                }
            )
    return pd.DataFrame(rows)
