"""The page shell of report.html: style, contents, the summary of what was left out."""

from __future__ import annotations

import html
import json
import re
from typing import Any

from analysis.report.writer import Writer, prose

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em}h2{margin-top:2em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:.5em 0;font-size:.85em}
caption{text-align:left;font-weight:600;padding:.3em 0}
th,td{border-bottom:1px solid #ddd;padding:.2em .5em;text-align:left;white-space:nowrap}
.table{overflow-x:auto;max-width:100%}
details{margin:.8em 0}summary{cursor:pointer;font-weight:600}
td.num,th.num{text-align:right;font-variant-numeric:tabular-nums}
figure{margin:1em 0}figure svg{max-width:100%;height:auto}
figcaption,.files{font-size:.8em;color:#555}
nav a{margin-right:1em}.meta{font-size:.8em;color:#555;white-space:pre-wrap;overflow-wrap:anywhere}
.not-computed,.warning,.not-computed-summary{color:#8a4b00}
.left-out{color:#555;font-style:italic}code.flag{white-space:nowrap;font-style:normal}
.table table{margin:0}.table{border:1px solid #eee;padding:0 .3em}
"""


def page(slug: str, writer: Writer, run: dict[str, Any]) -> str:
    """Return the whole report.html: title, contents, summary, the sections, metadata."""
    parts = writer.html_parts
    headings = re.findall(r'<h2 id="([^"]+)">([^<]+)</h2>', "".join(parts))
    nav = " ".join(f'<a href="#{anchor}">{title}</a>' for anchor, title in headings)
    meta = html.escape(json.dumps(run, indent=1))
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>avlab analysis: {html.escape(slug)}</title><style>{CSS}</style></head><body>"
        f"<h1>Analysis of {html.escape(slug)}</h1><nav>{nav}</nav>"
        + summary(writer)
        + _notes(run)
        + "\n".join(parts)
        + f'<h2 id="metadata">Reproducibility</h2><pre class="meta">{meta}</pre>'
        "</body></html>\n"
    )


def summary(writer: Writer) -> str:
    """List, at the top of the page, what was not computed and what warned."""
    items = [
        f"<li>{html.escape(entry['kind'])} {html.escape(entry['name'])}: not computed: "
        f"{prose(entry['reason'])}</li>"
        for entry in writer.not_computed
    ] + [
        f"<li>{html.escape(entry['kind'])} {html.escape(entry['name'])}: computed with a "
        f"warning ({html.escape(entry['warning'])})</li>"
        for entry in writer.warned
    ]
    left_out = "".join(
        f"<li>{html.escape(entry['topic'])}: {prose(entry['reason'])}</li>"
        for entry in writer.design_left_out
    )
    design = (
        '<div class="left-out"><p>Left out because the design does not support them:</p>'
        f"<ul>{left_out}</ul></div>"
        if left_out
        else ""
    )
    if not items:
        return design + '<p class="complete">Every table, test and figure was computed.</p>'
    return design + (
        '<div class="not-computed-summary"><p>With the answers so far, '
        f"{len(writer.not_computed)} item(s) could not be computed and {len(writer.warned)} "
        "warned; each is also noted where it would appear.</p><ul>" + "".join(items) + "</ul></div>"
    )


def _notes(run: dict[str, Any]) -> str:
    notes = run.get("reading_notes") or []
    if not notes:
        return ""
    items = "".join(f"<li>{html.escape(n)}</li>" for n in notes)
    return f'<div class="notes"><p>Reading the export:</p><ul>{items}</ul></div>'
