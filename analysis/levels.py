"""Answers per level of any factor: the response distribution and recognition per channel."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from analysis.coding import codes_of, count_cells, levels_of
from analysis.errors import InsufficientDataError


def level_table(
    df: pd.DataFrame,
    *,
    factor: str,
    labels: Sequence[str],
    levels: Sequence[str] | None = None,
    carriers: Mapping[str, str] | None = None,
    participant: str = "participant",
    response: str = "response",
) -> pd.DataFrame:
    """Break the forced-choice answers down by the levels of one factor.

    Per level: answers, participants, the percent of each response label and, for each
    channel that carries the response categories, the percent of answers that match that
    channel's level (the channel's recognition rate within this level of the factor).

    Parameters
    ----------
    df : DataFrame
        Forced-choice answers.
    factor : str
        The factor column (a speaker, a context, a channel...).
    labels : sequence of str
        Response labels in order.
    levels : sequence of str, optional
        The factor's levels in order (default: its categories, else
        :func:`analysis.coding.found_order`).
    carriers : mapping of str to str, optional
        Channel name (``audio``, ``visual``) -> factor column, for the channels that carry
        the categories.
    participant, response : str

    Returns
    -------
    DataFrame
        Columns ``factor, level, answers, participants, percent_<label>...,
        matches_<channel>_percent...``.

    Raises
    ------
    InsufficientDataError
        Without answers.

    Examples
    --------
    >>> df = pd.DataFrame({"participant": ["p", "q"], "spk": ["m", "f"],
    ...                    "face": ["sad", "sad"], "response": ["sad", "happy"]})
    >>> t = level_table(df, factor="spk", labels=["happy", "sad"], levels=["m", "f"],
    ...                 carriers={"visual": "face"})
    >>> t["matches_visual_percent"].tolist()
    [100.0, 0.0]
    """
    if df.empty:
        raise InsufficientDataError(f"answers per {factor}: no forced-choice answers")
    order = levels_of(df[factor], levels)
    codes = codes_of(df[factor], order, column=factor)
    counts = count_cells(
        [codes, codes_of(df[response], labels, column=response)], [len(order), len(labels)]
    )
    answers = counts.sum(axis=1)
    out = pd.DataFrame({"factor": factor, "level": order, "answers": answers})
    people = df.groupby(codes, observed=True)[participant].nunique()
    out["participants"] = people.reindex(range(len(order)), fill_value=0).to_numpy()
    with np.errstate(invalid="ignore", divide="ignore"):
        for j, label in enumerate(labels):
            out[f"percent_{label}"] = np.where(answers > 0, 100.0 * counts[:, j] / answers, np.nan)
    for channel, column in (carriers or {}).items():
        hit = (df[response].astype(str) == df[column].astype(str)).to_numpy()
        shown = df[column].astype(str).isin(list(labels)).to_numpy()
        hits = np.bincount(codes[shown], weights=hit[shown], minlength=len(order))
        n = np.bincount(codes[shown], minlength=len(order))
        with np.errstate(invalid="ignore", divide="ignore"):
            out[f"matches_{channel}_percent"] = np.where(n > 0, 100.0 * hits / n, np.nan)
    return out
