"""Validation shared by the synthesis settings dataclasses."""

from __future__ import annotations


def check_ranges(owner: str, values: dict[str, tuple[float, float, float]]) -> None:
    """Raise ValueError naming ``owner.field`` for the first (value, low, high) out of range."""
    for name, (value, low, high) in values.items():
        if not low <= value <= high:
            raise ValueError(f"{owner}.{name}={value} is outside {low}..{high}")
