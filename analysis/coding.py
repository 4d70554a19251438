"""Turn label columns into integer codes over a fixed, ordered set of levels."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd

from analysis.errors import AnalysisInputError

# The paper's order of its four emotions (Table 1's rows and columns). Without a definition
# to follow, levels with these names come first in this order (docs/decisions.md).
PAPER_EMOTIONS = ("neutral", "happy", "sad", "angry")


def levels_of(values: pd.Series, levels: Sequence[str] | None = None) -> list[str]:
    """Return the levels to use for a column: given ones, its categories, or a found order.

    Without given levels or categories (an export without a definition) the order is
    :func:`found_order`: the paper's emotions first in its order, then the other values
    in the order they first appear.

    Parameters
    ----------
    values : Series
    levels : sequence of str, optional

    Returns
    -------
    list of str

    Examples
    --------
    >>> levels_of(pd.Series(["sad", "calm", "neutral", "bored", "sad"]))
    ['neutral', 'sad', 'calm', 'bored']
    """
    if levels is not None:
        return [str(v) for v in levels]
    if isinstance(values.dtype, pd.CategoricalDtype) and values.cat.ordered:
        # Declared levels (the definition's, set by the reader); an unordered categorical is
        # only how answers.csv's text is stored, its categories every value of the file.
        return [str(v) for v in values.cat.categories]
    return found_order(values)


def found_order(values: Sequence[str] | pd.Series) -> list[str]:
    """Order the distinct non-empty values: the paper's emotions first, then first appearance.

    The app's export writes each participant's answers in the definition's trial order, so
    first appearance follows the declared levels there; alphabetical order would put
    ``angry`` before ``neutral`` and ``snr_10`` before ``snr_5``.

    Parameters
    ----------
    values : sequence of str or Series

    Returns
    -------
    list of str

    Examples
    --------
    >>> found_order(["angry", "happy", "Neutral", "angry"])
    ['Neutral', 'happy', 'angry']
    """
    if isinstance(values, pd.Series) and isinstance(values.dtype, pd.CategoricalDtype):
        distinct = values.dropna().unique()  # in order of appearance, found values only
    else:
        distinct = pd.unique(pd.Series(values, dtype=object).dropna())
    seen = [str(v) for v in distinct if str(v) != ""]
    rank = {name: i for i, name in enumerate(PAPER_EMOTIONS)}
    known = sorted((v for v in seen if v.lower() in rank), key=lambda v: rank[v.lower()])
    return known + [v for v in seen if v.lower() not in rank]


def codes_of(values: pd.Series, levels: Sequence[str], *, column: str) -> np.ndarray:
    """Return the integer code of each value in ``levels``, refusing unknown or empty values.

    Parameters
    ----------
    values : Series
    levels : sequence of str
    column : str
        Name used in the error message.

    Returns
    -------
    ndarray of int64

    Raises
    ------
    AnalysisInputError
        When a value is empty or not among the levels.
    """
    levels = list(levels)
    if isinstance(values.dtype, pd.CategoricalDtype):
        # Each category's place among the levels (-1: none), read through the row codes.
        places = pd.Index(levels).get_indexer(values.cat.categories.astype(str))
        row_codes = values.cat.codes.to_numpy()
        codes = np.where(row_codes < 0, -1, places[row_codes]).astype(np.int64)
    else:
        codes = pd.Categorical(values, categories=levels).codes.astype(np.int64)
    if (codes < 0).any():
        bad = values[codes < 0]
        shown = sorted({str(v) for v in bad.head(1000)})[:5]
        raise AnalysisInputError(
            f"column {column!r}: {len(bad)} value(s) empty or not among the levels {levels}, "
            f"e.g. {shown}"
        )
    return codes


def count_cells(codes: Sequence[np.ndarray], sizes: Sequence[int]) -> np.ndarray:
    """Count rows per combination of codes, as an array of shape ``sizes``.

    Parameters
    ----------
    codes : sequence of ndarray
        One integer code array per dimension, all of the same length.
    sizes : sequence of int
        Number of levels of each dimension.

    Returns
    -------
    ndarray of int64
    """
    flat = np.zeros(len(codes[0]), dtype=np.int64)
    for code, size in zip(codes, sizes, strict=True):
        flat *= size
        flat += code
    return np.bincount(flat, minlength=int(np.prod(sizes))).reshape(tuple(sizes))


def text_of(values: pd.Series) -> pd.Series:
    """Return ``values`` as their text (``astype(str)``'s spelling), categorical when they are."""
    if not isinstance(values.dtype, pd.CategoricalDtype):
        return values.astype(str)
    text = values.cat.rename_categories([str(c) for c in values.cat.categories])
    if text.isna().any():  # astype(str) spells a missing value "nan"
        if "nan" not in text.cat.categories:
            text = text.cat.add_categories(["nan"])
        text = text.fillna("nan")
    return text.cat.as_unordered()


def same_text(a: pd.Series, b: pd.Series) -> pd.Series:
    """Return where two text columns hold the same text (categoricals of any categories)."""
    if isinstance(a.dtype, pd.CategoricalDtype) and isinstance(b.dtype, pd.CategoricalDtype):
        # Compare the codes of one set of categories: no string per answer.
        shared = pd.Index(a.cat.categories).union(pd.Index(b.cat.categories))
        return pd.Series(
            a.cat.set_categories(shared).cat.codes.to_numpy()
            == b.cat.set_categories(shared).cat.codes.to_numpy(),
            index=a.index,
        )
    return a.astype(str) == b.astype(str)
