"""Render result frames as Markdown, LaTeX and HTML text (rounding happens only here)."""

from __future__ import annotations

import html
import math
import re
from collections.abc import Iterator

import numpy as np
import pandas as pd

BOLD = re.compile(r"\*\*(.+?)\*\*")
LATEX_SPECIALS = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
}
INTEGER_WORDS = (
    "count",
    "n",
    "hits",
    "answers",
    "participants",
    "items",
    "ratings",
    "parameters",
    "df",
    "excluded",
    "listeners",
    "chose_first",
    "stimuli",
    "uses",
    "total",
    "above_half",
    "below_half",
    "ties",
)


def format_p(p: float) -> str:
    """Format a p-value as APA does: three decimals, ``< .001`` below, no leading zero.

    Parameters
    ----------
    p : float

    Returns
    -------
    str

    Examples
    --------
    >>> format_p(0.0213), format_p(0.00001), format_p(1.0)
    ('.021', '< .001', '1')
    """
    if p is None or (isinstance(p, float) and math.isnan(p)):
        return ""
    if p < 0.001:
        return "< .001"
    if p >= 0.9995:
        return "1"
    return f"{p:.3f}".lstrip("0")


def _format_value(column: str, value: object) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else ""
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        name = column.lower()
        if name == "p" or name.startswith("p_"):
            return format_p(float(value))
        if name.split("_")[0] in INTEGER_WORDS and float(value).is_integer():
            return str(int(value))
        if "percent" in name or name.startswith("ci"):
            return f"{value:.1f}"
        return f"{value:.3f}"
    return str(value)


def format_frame(df: pd.DataFrame) -> pd.DataFrame:
    """Turn a result frame into strings for display, rounding by column name.

    Parameters
    ----------
    df : DataFrame

    Returns
    -------
    DataFrame of str
        p-values APA style, percents and intervals to one decimal, counts as integers,
        other numbers to three decimals; ``**text**`` marks bold cells.
    """
    out = pd.DataFrame(index=df.index)
    for column in df.columns:
        out[str(column)] = [_format_value(str(column), v) for v in df[column].tolist()]
    return out


def _is_number(values: pd.Series) -> bool:
    return pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values)


def _formatted_rows(df: pd.DataFrame, chunk: int = 10_000) -> Iterator[tuple[str, ...]]:
    """Yield the rows of :func:`format_frame` a chunk at a time: a table of 226,000 rows
    (channel following per participant of a million answers) formatted at once held 120 MB
    of strings."""
    for start in range(0, len(df), chunk):
        yield from format_frame(df.iloc[start : start + chunk]).itertuples(index=False)


def markdown_lines(df: pd.DataFrame) -> Iterator[str]:
    """Yield the lines of :func:`to_markdown`, each ending in a newline (to write a file)."""
    columns = [str(c) for c in df.columns]
    yield "| " + " | ".join(columns) + " |\n"
    yield "| " + " | ".join("---" for _ in columns) + " |\n"
    for row in _formatted_rows(df):
        yield "| " + " | ".join(c.replace("|", r"\|") for c in row) + " |\n"


def to_markdown(df: pd.DataFrame) -> str:
    """Render a frame as a GitHub-flavoured Markdown table (formatted by :func:`format_frame`).

    Parameters
    ----------
    df : DataFrame

    Returns
    -------
    str
    """
    return "".join(markdown_lines(df))


def _latex_escape(text: str) -> str:
    # Odd pieces of a split on the bold markup are the bold ones.
    pieces = BOLD.split(text)
    escaped = ["".join(LATEX_SPECIALS.get(ch, ch) for ch in piece) for piece in pieces]
    return "".join(rf"\textbf{{{p}}}" if i % 2 else p for i, p in enumerate(escaped))


def latex_lines(df: pd.DataFrame, *, caption: str = "", label: str = "") -> Iterator[str]:
    """Yield the lines of :func:`to_latex`, each ending in a newline (to write a file)."""
    align = "".join("r" if _is_number(df[c]) else "l" for c in df.columns)
    lines = [r"\begin{table}[ht]", r"\centering"]
    if caption:
        lines.append(rf"\caption{{{_latex_escape(caption)}}}")
    if label:
        lines.append(rf"\label{{{label}}}")
    lines += [
        rf"\begin{{tabular}}{{{align}}}",
        r"\toprule",
        " & ".join(_latex_escape(str(c)) for c in df.columns) + r" \\",
        r"\midrule",
    ]
    for line in lines:
        yield line + "\n"
    for row in _formatted_rows(df):
        yield " & ".join(_latex_escape(c) for c in row) + r" \\" + "\n"
    yield r"\bottomrule" + "\n" + r"\end{tabular}" + "\n" + r"\end{table}" + "\n"


def to_latex(df: pd.DataFrame, *, caption: str = "", label: str = "") -> str:
    """Render a frame as a booktabs LaTeX table.

    Parameters
    ----------
    df : DataFrame
    caption, label : str

    Returns
    -------
    str
    """
    return "".join(latex_lines(df, caption=caption, label=label))


def to_html(df: pd.DataFrame, *, caption: str = "") -> str:
    """Render a frame as an HTML table (numbers right-aligned by the class ``num``).

    Parameters
    ----------
    df : DataFrame
    caption : str

    Returns
    -------
    str
    """
    shown = format_frame(df)
    numeric = [_is_number(df[c]) for c in df.columns]

    def cell(text: str, tag: str, is_num: bool) -> str:
        body = BOLD.sub(r"<strong>\1</strong>", html.escape(text))
        attribute = ' class="num"' if is_num else ""
        return f"<{tag}{attribute}>{body}</{tag}>"

    head = "".join(cell(c, "th", n) for c, n in zip(shown.columns, numeric, strict=True))
    rows = [
        "<tr>" + "".join(cell(v, "td", n) for v, n in zip(row, numeric, strict=True)) + "</tr>"
        for row in shown.itertuples(index=False)
    ]
    cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
    return f"<table>{cap}<thead><tr>{head}</tr></thead><tbody>" + "".join(rows) + "</tbody></table>"
