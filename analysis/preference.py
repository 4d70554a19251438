"""Pairwise preference (Table 2): condition shares per pair, binomial tests, A/B position."""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
import pandas as pd
import statsmodels.api as sm
from scipy import stats
from statsmodels.stats.descriptivestats import sign_test
from statsmodels.tools.sm_exceptions import PerfectSeparationWarning, SingularMatrixWarning

from analysis.errors import AnalysisInputError, InsufficientDataError
from analysis.multiple import adjust_p


def _check(df: pd.DataFrame, columns: Sequence[str]) -> None:
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise AnalysisInputError(f"preference: no column(s) {missing} in the pairwise answers")
    if df.empty:
        raise InsufficientDataError("preference: no pairwise answers")


def preference_table(
    df: pd.DataFrame,
    *,
    pair: str = "pair",
    condition: str = "chosen_condition",
    conditions: Sequence[str] | None = None,
    pairs: Sequence[str] | None = None,
) -> pd.DataFrame:
    """Count choices per pair and condition with Wilson and exact intervals and tests.

    The binomial test of each pair (two-sided, against .5) is valid because every choice
    in a pair comes from a different participant; Holm's correction runs over the pairs.

    Parameters
    ----------
    df : DataFrame
        Pairwise answers, one choice per row.
    pair, condition : str
        Columns of the pair id and of the chosen stimulus's condition.
    conditions, pairs : sequence of str, optional
        Orders (default: order of appearance, sorted).

    Returns
    -------
    DataFrame
        Columns ``pair, condition, count, n, percent, ci_low, ci_high, ci_exact_low,
        ci_exact_high, p, p_holm`` (intervals are 95 %, in percent).

    Examples
    --------
    >>> df = pd.DataFrame({"pair": ["x"] * 10, "chosen_condition": ["b"] * 9 + ["u"]})
    >>> round(float(preference_table(df).loc[0, "p"]), 4)
    0.0215
    """
    _check(df, [pair, condition])
    conditions = list(conditions) if conditions else sorted(df[condition].unique())
    pairs = list(pairs) if pairs else sorted(df[pair].unique())
    counts = (
        df.groupby([pair, condition], observed=True)
        .size()
        .reindex(pd.MultiIndex.from_product([pairs, conditions]), fill_value=0)
    )
    rows, p_by_pair = [], {}
    for pid in pairs:
        n = int(counts.loc[pid].sum())
        for cond in conditions:
            k = int(counts.loc[(pid, cond)])
            row = {
                "pair": pid,
                "condition": cond,
                "count": k,
                "n": n,
                "percent": 100.0 * k / n if n else np.nan,
            }
            row.update(_intervals(k, n))
            rows.append(row)
        first = int(counts.loc[(pid, conditions[0])])
        p_by_pair[pid] = stats.binomtest(first, n, 0.5).pvalue if n else np.nan
    out = pd.DataFrame(rows)
    holm = dict(zip(p_by_pair, adjust_p(list(p_by_pair.values())), strict=True))
    out["p"] = out["pair"].map(p_by_pair)
    out["p_holm"] = out["pair"].map(holm)
    return out


def _intervals(k: int, n: int) -> dict[str, float]:
    if n == 0:
        return dict.fromkeys(["ci_low", "ci_high", "ci_exact_low", "ci_exact_high"], np.nan)
    res = stats.binomtest(k, n, 0.5)
    wilson = res.proportion_ci(method="wilson")
    exact = res.proportion_ci(method="exact")
    return {
        "ci_low": 100 * wilson.low,
        "ci_high": 100 * wilson.high,
        "ci_exact_low": 100 * exact.low,
        "ci_exact_high": 100 * exact.high,
    }


def position_table(
    df: pd.DataFrame,
    *,
    pair: str = "pair",
    first: str = "first",
    chosen: str = "chosen",
    participant: str = "participant",
) -> pd.DataFrame:
    """Rate at which the first-shown (A, left) stimulus was chosen, per pair and overall.

    Parameters
    ----------
    df : DataFrame
        Pairwise answers.
    pair, first, chosen, participant : str
        Column names.

    Returns
    -------
    DataFrame
        Columns ``pair, n, chose_first, percent, ci_low, ci_high, p, note``; the overall row
        pools pairs, so its binomial p is descriptive when participants judged several.
    """
    _check(df, [pair, first, chosen])
    picked_first = df[chosen].astype(str) == df[first].astype(str)
    rows = []
    groups = [(pid, picked_first[df[pair] == pid]) for pid in sorted(df[pair].unique())]
    groups.append(("all pairs", picked_first))
    repeated = df.groupby(participant).size().max() > 1 if participant in df else False
    for pid, flags in groups:
        k, n = int(flags.sum()), len(flags)
        wilson = stats.binomtest(k, n, 0.5).proportion_ci(method="wilson")
        note = (
            "pooled over pairs: descriptive, participants judged several pairs"
            if pid == "all pairs" and repeated
            else "exact binomial vs .5"
        )
        rows.append(
            {
                "pair": pid,
                "n": n,
                "chose_first": k,
                "percent": 100 * k / n,
                "ci_low": 100 * wilson.low,
                "ci_high": 100 * wilson.high,
                "p": stats.binomtest(k, n, 0.5).pvalue,
                "note": note,
            }
        )
    return pd.DataFrame(rows)


def order_model(
    df: pd.DataFrame,
    *,
    condition: str = "chosen_condition",
    first: str = "first",
    chosen: str = "chosen",
    target: str,
) -> pd.DataFrame:
    """Fit logit P(target chosen) = b0 + b1 x order, order = +.5 when target was shown first.

    b0 is the order-balanced preference, b1 the position effect (Bradley-Terry with an order
    term, for two conditions).

    Parameters
    ----------
    df : DataFrame
        Pairwise answers of a two-condition test.
    condition, first, chosen : str
        Column names.
    target : str
        The condition whose choice is modelled (e.g. ``bimodal``).

    Returns
    -------
    DataFrame
        Columns ``term, estimate, se, z, p, note``.

    Raises
    ------
    InsufficientDataError
        When the order or the choice did not vary, or the order separates the choices.
    """
    _check(df, [condition, first, chosen])
    y = (df[condition] == target).astype(float).to_numpy()
    chose_first = (df[chosen].astype(str) == df[first].astype(str)).to_numpy()
    target_first = np.where(chose_first, y == 1, y == 0)
    terms = [f"b0: {target} (order-balanced)", "b1: shown first"]
    problems = []
    if len(np.unique(target_first)) < 2:
        problems.append(f"{target} was always shown {'first' if target_first[0] else 'second'}")
    if len(np.unique(y)) < 2:
        problems.append(f"{target} was {'always' if y[0] else 'never'} chosen")
    if problems:
        raise InsufficientDataError(
            "the order model needs both orders and both choices; so far " + " and ".join(problems)
        )
    x = sm.add_constant(np.where(target_first, 0.5, -0.5), has_constant="add")
    with warnings.catch_warnings(record=True) as caught:
        # Separation is expected with few listeners: caught here and refused below.
        for category in (PerfectSeparationWarning, SingularMatrixWarning, RuntimeWarning):
            warnings.simplefilter("always", category)
        result = sm.GLM(y, x, family=sm.families.Binomial()).fit()
    if any(issubclass(w.category, PerfectSeparationWarning) for w in caught):
        # With separation the likelihood has no maximum: the estimates printed would be
        # wherever the iterations stopped.
        raise InsufficientDataError(
            "the order predicts every choice so far (perfect separation): the logit has no "
            "finite estimate"
        )
    note = "; ".join(sorted({str(w.message).splitlines()[0] for w in caught}))
    return pd.DataFrame(
        {
            "term": terms,
            "estimate": result.params,
            "se": result.bse,
            "z": result.tvalues,
            "p": result.pvalues,
            "note": note,
        }
    )


def listener_preference(
    df: pd.DataFrame,
    *,
    participant: str = "participant",
    condition: str = "chosen_condition",
    target: str,
) -> pd.DataFrame:
    """Test, with listeners as the unit, whether they prefer ``target`` across pairs.

    Parameters
    ----------
    df : DataFrame
        Pairwise answers.
    participant, condition : str
    target : str

    Returns
    -------
    DataFrame
        One row: ``listeners, mean_percent, above_half, below_half, ties, sign_statistic,
        p``; ties (exactly half) are dropped by the sign test.

    Raises
    ------
    InsufficientDataError
        When every listener is a tie.
    """
    _check(df, [participant, condition])
    share = df.assign(y=df[condition] == target).groupby(participant)["y"].mean()
    if (share == 0.5).all():
        raise InsufficientDataError(
            f"every listener so far chose {target} in exactly half of their pairs: the sign "
            "test has no untied listener"
        )
    statistic, p = sign_test(share.to_numpy(), mu0=0.5)
    return pd.DataFrame(
        [
            {
                "target": target,
                "listeners": len(share),
                "mean_percent": 100 * share.mean(),
                "above_half": int((share > 0.5).sum()),
                "below_half": int((share < 0.5).sum()),
                "ties": int((share == 0.5).sum()),
                "sign_statistic": float(statistic),
                "p": float(p),
            }
        ]
    )
