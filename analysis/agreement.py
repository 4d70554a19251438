"""Agreement between listeners as raters: Fleiss' kappa with an item bootstrap (section 4)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from analysis.coding import codes_of, count_cells
from analysis.errors import InsufficientDataError


def fleiss_kappa(table: np.ndarray) -> float:
    """Return Fleiss' kappa of an items x categories count table.

    Items may have different numbers of ratings (P_i uses each item's own n_i; items rated
    fewer than twice are left out); with equal n it is Fleiss' (1971) formula.

    Parameters
    ----------
    table : ndarray of shape (items, categories)

    Returns
    -------
    float

    Examples
    --------
    >>> round(fleiss_kappa(np.array([[3, 0], [0, 3], [3, 0]])), 3)
    1.0
    """
    return float(_kappas(np.asarray(table, dtype=float)[None])[0])


def _kappas(tables: np.ndarray) -> np.ndarray:
    n_i = tables.sum(axis=2)
    rated = n_i >= 2
    with np.errstate(divide="ignore", invalid="ignore"):
        p_i = np.where(rated, ((tables**2).sum(axis=2) - n_i) / (n_i * (n_i - 1)), 0.0)
        p_bar = p_i.sum(axis=1) / rated.sum(axis=1)
        used = np.where(rated[..., None], tables, 0.0)
        p_j = used.sum(axis=1) / used.sum(axis=(1, 2))[:, None]
        p_e = (p_j**2).sum(axis=1)
        return (p_bar - p_e) / (1 - p_e)


def fleiss_table(
    df: pd.DataFrame,
    *,
    item: str,
    response: str = "response",
    labels: Sequence[str],
    subsets: Mapping[str, pd.Series],
    n_bootstrap: int = 9999,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Compute Fleiss' kappa per subset of items, with a percentile bootstrap over items.

    Parameters
    ----------
    df : DataFrame
        Forced-choice answers; each participant is a rater.
    item : str
        Column identifying the rated item (e.g. ``trial``).
    response : str
        Response column.
    labels : sequence of str
        Response categories.
    subsets : mapping of str to boolean Series
        Name -> row mask, e.g. congruent, incongruent, all.
    n_bootstrap : int
        Bootstrap resamples of the items.
    rng : numpy.random.Generator

    Returns
    -------
    DataFrame
        Columns ``subset, items, ratings, kappa, kappa_low, kappa_high`` (95 % percentile).

    Raises
    ------
    InsufficientDataError
        When no subset has a defined kappa: no trial rated twice, or a single label used.
    """
    per_trial = df[item].astype(str).value_counts()
    if per_trial.empty or per_trial.max() < 2:
        raise InsufficientDataError(
            "no trial has been rated by two participants yet: agreement between "
            "listeners needs at least two ratings of the same trial"
        )
    rows = []
    for name, mask in subsets.items():
        part = df.loc[mask]
        if part.empty:
            continue
        item_ids, item_codes = np.unique(part[item].astype(str).to_numpy(), return_inverse=True)
        table = count_cells(
            [item_codes, codes_of(part[response], labels, column=response)],
            [len(item_ids), len(labels)],
        ).astype(float)
        kappa = fleiss_kappa(table)
        boot = np.empty(n_bootstrap)
        for start in range(0, n_bootstrap, 1000):
            stop = min(n_bootstrap, start + 1000)
            idx = rng.integers(0, len(item_ids), size=(stop - start, len(item_ids)))
            boot[start:stop] = _kappas(table[idx])
        finite = boot[np.isfinite(boot)]
        # One rater per item (a single participant) leaves kappa undefined: no interval.
        low, high = np.percentile(finite, [2.5, 97.5]) if len(finite) > 1 else (np.nan, np.nan)
        rows.append(
            {
                "subset": name,
                "items": len(item_ids),
                "ratings": int(table.sum()),
                "kappa": kappa,
                "kappa_low": low,
                "kappa_high": high,
            }
        )
    out = pd.DataFrame(
        rows, columns=["subset", "items", "ratings", "kappa", "kappa_low", "kappa_high"]
    )
    if out["kappa"].isna().all():
        raise InsufficientDataError(
            "every rating so far is the same label, so chance agreement is 1 and kappa is 0/0"
        )
    return out
