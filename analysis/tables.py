"""Render result frames as Markdown, LaTeX and HTML text (rounding happens only here)."""

from __future__ import annotations

import html
import math
import re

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


def to_markdown(df: pd.DataFrame) -> str:
    """Render a frame as a GitHub-flavoured Markdown table (formatted by :func:`format_frame`).

    Parameters
    ----------
    df : DataFrame

    Returns
    -------
    str
    """
    shown = format_frame(df)
    cells = [[c.replace("|", r"\|") for c in row] for row in shown.itertuples(index=False)]
    header = "| " + " | ".join(shown.columns) + " |"
    rule = "| " + " | ".join("---" for _ in shown.columns) + " |"
    body = ["| " + " | ".join(row) + " |" for row in cells]
    return "\n".join([header, rule, *body]) + "\n"


def _latex_escape(text: str) -> str:
    # Odd pieces of a split on the bold markup are the bold ones.
    pieces = BOLD.split(text)
    escaped = ["".join(LATEX_SPECIALS.get(ch, ch) for ch in piece) for piece in pieces]
    return "".join(rf"\textbf{{{p}}}" if i % 2 else p for i, p in enumerate(escaped))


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
    shown = format_frame(df)
    align = "".join("r" if _is_number(df[c]) else "l" for c in df.columns)
    lines = [r"\begin{table}[ht]", r"\centering"]
    if caption:
        lines.append(rf"\caption{{{_latex_escape(caption)}}}")
    if label:
        lines.append(rf"\label{{{label}}}")
    lines += [
        rf"\begin{{tabular}}{{{align}}}",
        r"\toprule",
        " & ".join(_latex_escape(c) for c in shown.columns) + r" \\",
        r"\midrule",
    ]
    lines += [
        " & ".join(_latex_escape(c) for c in row) + r" \\" for row in shown.itertuples(index=False)
    ]
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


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
