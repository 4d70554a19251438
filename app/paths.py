"""Where avlab's files are: in a checkout, or inside the installed package.

A checkout keeps ``static/``, ``migrations/`` and ``examples/`` at its top level, beside the
packages. A wheel cannot install top-level data folders, so the build (setup.py) maps them
into the ``app`` package (``app/static``...); whichever exists is used.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
CHECKOUT = PACKAGE.parent


def resource(name: str) -> Path:
    """Return the folder ``name`` of the installed package, or the checkout's."""
    installed = PACKAGE / name
    return installed if installed.is_dir() else CHECKOUT / name


def in_checkout() -> bool:
    """Tell whether avlab runs from a source checkout (an editable install counts)."""
    return (CHECKOUT / "pyproject.toml").is_file() and not (PACKAGE / "static").is_dir()


STATIC = resource("static")
MIGRATIONS = resource("migrations")
EXAMPLES = resource("examples")
