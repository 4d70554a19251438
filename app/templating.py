"""Template filters."""

from __future__ import annotations

from flask import Flask
from markupsafe import Markup, escape


def paragraphs(text: str | None) -> Markup:
    """Render plain text as HTML paragraphs (blank lines separate them), escaped."""
    blocks = [b.strip() for b in (text or "").split("\n\n") if b.strip()]
    return Markup("".join(f"<p>{escape(b)}</p>" for b in blocks))


def register(app: Flask) -> None:
    """Install the filters."""
    app.add_template_filter(paragraphs, "paragraphs")
