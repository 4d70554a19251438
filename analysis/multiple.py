"""Multiple-comparison corrections that leave missing p-values missing."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from statsmodels.stats.multitest import multipletests


def adjust_p(p: Sequence[float], *, method: str = "holm") -> np.ndarray:
    """Adjust a family of p-values (``holm`` or ``fdr_bh``), ignoring NaN entries.

    Parameters
    ----------
    p : sequence of float
        Raw p-values; NaN for tests that could not be computed.
    method : str
        A :func:`statsmodels.stats.multitest.multipletests` method.

    Returns
    -------
    ndarray
        Adjusted p-values, NaN where the input was NaN.

    Examples
    --------
    >>> adjust_p([0.01, 0.04, float("nan")]).round(3).tolist()
    [0.02, 0.04, nan]
    """
    values = np.asarray(p, dtype=float)
    out = np.full(values.shape, np.nan)
    ok = ~np.isnan(values)
    if ok.any():
        out[ok] = multipletests(values[ok], method=method)[1]
    return out
