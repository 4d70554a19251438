"""The writer of the report folder: tables in three formats, figures in two, the page parts.

It collects the files written, the HTML of each section, what was not computed and what a
library warned about; the sections call it, and only it writes files.
"""

from __future__ import annotations

import html
import re
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import pandas as pd

from analysis.errors import InsufficientDataError
from analysis.tables import latex_lines, markdown_lines, to_html

# A command-line flag and its argument ("--audio-factor NAME"): kept on one line, since a
# browser otherwise breaks "--" across lines and the reader copies "-" and "-audio-factor".
_FLAG = re.compile(r"--[a-z][a-z-]*(?: [A-Z]+\b)?")


def prose(text: str) -> str:
    """Return ``text`` escaped for HTML, with command-line flags set as unbreakable code.

    Examples
    --------
    >>> prose("give --audio-factor NAME <here>")
    'give <code class="flag">--audio-factor NAME</code> &lt;here&gt;'
    """
    return _FLAG.sub(lambda m: f'<code class="flag">{m.group(0)}</code>', html.escape(text))


T = TypeVar("T")
# Warnings about the code rather than the data: not recorded in the report, passed on.
PASSED_ON = (DeprecationWarning, PendingDeprecationWarning, FutureWarning)


@dataclass
class Writer:
    """Collects the files written, the HTML of each section and what was not computed."""

    out_dir: Path
    figures: bool = True
    written: list[Path] = field(default_factory=list)
    html_parts: list[str] = field(default_factory=list)
    not_computed: list[dict[str, str]] = field(default_factory=list)
    warned: list[dict[str, str]] = field(default_factory=list)
    design_left_out: list[dict[str, str]] = field(default_factory=list)
    kinds_left_out: set[str] = field(default_factory=set)  # kinds the study has no block of

    def compute(self, kind: str, name: str, caption: str, fn: Callable[[], T]) -> T | None:
        """Run one computation; on too little data note why and return None.

        Warnings of the libraries (a degenerate fit, a test on constant values) do not
        stop the report: the result is kept and the warning is shown beside it and listed
        in metadata.json. Deprecation warnings are passed on, since they concern the code.
        """
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                result = fn()
            except InsufficientDataError as exc:
                self.skip(kind, name, caption, str(exc))
                result = None
        messages: list[str] = []
        for w in caught:
            if issubclass(w.category, PASSED_ON):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
                continue
            message = f"{w.category.__name__}: {str(w.message).splitlines()[0]}"
            # A warning on the way to "not computed" says nothing more about a result.
            if result is not None and message not in messages:
                messages.append(message)
        for message in messages:
            self.warned.append({"kind": kind, "name": name, "warning": message})
            self.html_parts.append(
                f'<p class="warning"><strong>{html.escape(caption)}</strong>: computed with a '
                f"warning ({html.escape(message)})</p>"
            )
        return result

    def skip(
        self,
        kind: str,
        name: str,
        caption: str,
        reason: str,
        *,
        header: list[str] | None = None,
    ) -> None:
        """Write "not computed: reason" in place of a table, test or figure.

        A table given a ``header`` is still written, empty, with those columns (the
        contract tables); any other table or figure that was not computed has no file.
        """
        self.not_computed.append({"kind": kind, "name": name, "reason": reason})
        self.html_parts.append(
            f'<p class="not-computed"><strong>{html.escape(caption)}</strong>: not computed: '
            f"{prose(reason)}</p>"
        )
        if header is not None:
            self.table(name, pd.DataFrame(columns=header), caption, show=False)

    def table(
        self,
        name: str,
        df: pd.DataFrame | Callable[[], pd.DataFrame] | None,
        caption: str,
        *,
        display: pd.DataFrame | None = None,
        show: bool = True,
    ) -> pd.DataFrame | None:
        """Write a table (computing it first when given a function); return it or None."""
        if callable(df):
            df = self.compute("table", name, caption, df)
        if df is None:
            return None
        tables = self.out_dir / "tables"
        tables.mkdir(parents=True, exist_ok=True)
        shown = df if display is None else display
        # Each file written as it is formatted: the three texts of a table of 226,000 rows
        # (and its formatted cells) held at once were 200 MB.
        csv, md, tex = (tables / f"{name}.{ext}" for ext in ("csv", "md", "tex"))
        df.to_csv(csv, index=False, lineterminator="\n", encoding="utf-8")
        with md.open("w", encoding="utf-8") as out:
            out.write(f"{caption}\n\n")
            out.writelines(markdown_lines(shown))
        with tex.open("w", encoding="utf-8") as out:
            out.writelines(latex_lines(shown, caption=caption, label=f"tab:{name}"))
        self.written += [csv, md, tex]
        if show:
            links = " ".join(
                f'<a href="tables/{name}.{ext}">{ext}</a>' for ext in ("csv", "md", "tex")
            )
            self.html_parts.append(
                f'<div class="table">{to_html(shown, caption=caption)}'
                f'<p class="files">{links}</p></div>'
            )
        return df

    def figure(self, name: str, draw: Callable[[], Any], caption: str) -> None:
        """Draw a figure and write it as PNG and SVG (nothing when figures are off)."""
        if not self.figures:
            return
        fig = self.compute("figure", name, caption, draw)
        if fig is None:
            return
        figures = self.out_dir / "figures"
        figures.mkdir(parents=True, exist_ok=True)
        png, svg = figures / f"{name}.png", figures / f"{name}.svg"
        fig.savefig(png, dpi=150)
        fig.savefig(svg)
        self.written += [png, svg]
        inline = re.sub(r"^.*?(<svg)", r"\1", svg.read_text(encoding="utf-8"), flags=re.S)
        self.html_parts.append(
            f"<figure>{inline}<figcaption>{html.escape(caption)} "
            f'<a href="figures/{name}.png">png</a> <a href="figures/{name}.svg">svg</a>'
            "</figcaption></figure>"
        )

    @contextmanager
    def folded(self, summary: str) -> Iterator[None]:
        """Put what is written inside the block into a folded ``<details>`` element."""
        self.html_parts.append(f"<details><summary>{html.escape(summary)}</summary>")
        yield
        self.html_parts.append("</details>")

    def text(self, heading: str | None, *paragraphs: str) -> None:
        """Write an optional section heading (with its anchor) and paragraphs."""
        if heading:
            anchor = re.sub(r"[^a-z0-9]+", "-", heading.lower()).strip("-")
            self.html_parts.append(f'<h2 id="{anchor}">{html.escape(heading)}</h2>')
        self.html_parts += [f"<p>{prose(p)}</p>" for p in paragraphs]

    def left_out(self, heading: str, topic: str, reason: str) -> None:
        """Write a section that the design does not support: its heading and the reason."""
        self.design_left_out.append({"topic": topic, "reason": reason})
        self.text(heading)
        self.html_parts.append(
            f'<p class="left-out">{prose(reason[:1].upper() + reason[1:])}: left out '
            "for this design.</p>"
        )


def drawn(size: tuple[float, float], plot: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """Return a new matplotlib Figure of ``size`` with ``plot(*args, ax=..., **kwargs)`` drawn."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    plot(*args, ax=fig.add_subplot(), **kwargs)
    return fig


def slug(text: object) -> str:
    """Return ``text`` as a lower-case file-name part (runs of other characters as ``_``)."""
    return re.sub(r"[^A-Za-z0-9]+", "_", str(text)).strip("_").lower()
