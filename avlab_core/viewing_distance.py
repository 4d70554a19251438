"""The viewing-distance estimate (``requirements.viewing_distance``): pure arithmetic and the
check of what the browser measured, free of Flask and SQL.

The method is the virtual chinrest of Li, Joo, Yeatman and Reinecke (2020, Scientific
Reports 10:904, doi:10.1038/s41598-019-57204-1), as jsPsych's virtual-chinrest plugin runs it
(https://www.jspsych.org/plugins/jspsych-virtual-chinrest/): the participant resizes an
on-screen card to the size of a real card of ISO/IEC 7810 ID-1 (85.60 x 53.98 mm), which
gives the screen's pixels per millimetre; then, one eye closed, fixates a square while a dot
sweeps away from it and presses when the dot vanishes into the blind spot, about 13.5
degrees from the fixation point: the dot-to-square distance (mm) over tan(13.5 deg) is the
distance from the eye to the screen. Each sweep is one estimate; the mean of the
repetitions (five by default, as in the plugin) is the one stored.

The browser sends the raw measures (the card's width and each sweep's distance, in CSS
pixels); the estimate is computed here, so the stored figure never depends on a client's
arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

CARD_WIDTH_MM = 85.60  # ISO/IEC 7810 ID-1
CARD_HEIGHT_MM = 53.98
BLIND_SPOT_DEG = 13.5  # the blind spot's angle from the fixation point (Li et al. 2020)
# Bounds of a plausible measure: CSS pixels are about 3.8 per mm on a desktop screen and
# rarely beyond 1 to 20 on any; nobody sits nearer than 10 cm or farther than 3 m from the
# screen. Outside them the participant misread the instructions (or the request is forged).
PX_PER_MM_RANGE = (1.0, 20.0)
DISTANCE_CM_RANGE = (10.0, 300.0)
MAX_REPETITIONS = 10
# 90 degrees across is twice the distance (1.2 m at 60 cm): wider than a desk's screen, so
# more is a mistake (a size in px or cm given for one in degrees).
MAX_VIDEO_DEG = 90
METHODS = ("card", "blind_spot")


class MeasureInvalid(ValueError):
    """What the browser sent is no measure; the message names the field."""


@dataclass(frozen=True)
class Estimate:
    """The stored estimate: pixels per mm, and the distance (None with the card alone)."""

    px_per_mm: float
    viewing_distance_cm: float | None


def px_per_mm(card_width_px: float) -> float:
    """Return CSS pixels per millimetre from the on-screen card's width in CSS pixels."""
    return card_width_px / CARD_WIDTH_MM


def distance_cm(blind_spot_px: Sequence[float], px_mm: float) -> float:
    """Return the mean viewing distance (cm) of the sweeps' dot-to-square distances (px)."""
    tan = math.tan(math.radians(BLIND_SPOT_DEG))
    per_sweep = [(px / px_mm) / tan for px in blind_spot_px]  # mm, one estimate per sweep
    return sum(per_sweep) / len(per_sweep) / 10


def degrees_to_px(degrees: float, px_mm: float, distance: float) -> float:
    """Return the CSS pixels that span ``degrees`` of visual angle, centred on the line of
    sight, at ``distance`` cm on a screen of ``px_mm`` pixels per mm."""
    return 2 * distance * 10 * math.tan(math.radians(degrees) / 2) * px_mm


def _number(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MeasureInvalid(f"{field} must be a number of CSS pixels")
    if value <= 0:
        raise MeasureInvalid(f"{field} must be more than 0 pixels")
    return float(value)


def estimate(body: Mapping[str, Any], method: str, repetitions: int) -> Estimate:
    """Check the browser's measures for a study's ``method`` and return the estimate.

    ``body`` has ``card_width_px`` and, for ``blind_spot``, ``blind_spot_px`` (one distance per
    sweep, ``repetitions`` of them). Raise ``MeasureInvalid`` naming what is wrong.
    """
    width = _number(body.get("card_width_px"), "card_width_px")
    px_mm = px_per_mm(width)
    low, high = PX_PER_MM_RANGE
    if not low <= px_mm <= high:
        raise MeasureInvalid(
            f"card_width_px {width:g} gives {px_mm:.2f} pixels per mm, outside {low:g} to "
            f"{high:g}: the card was not resized to a real card"
        )
    if method == "card":
        return Estimate(px_mm, None)
    sweeps = body.get("blind_spot_px")
    if not isinstance(sweeps, list) or len(sweeps) != repetitions:
        raise MeasureInvalid(f"blind_spot_px must be a list of {repetitions} distances")
    values = [_number(v, f"blind_spot_px[{i}]") for i, v in enumerate(sweeps)]
    cm = distance_cm(values, px_mm)
    low, high = DISTANCE_CM_RANGE
    if not low <= cm <= high:
        raise MeasureInvalid(
            f"blind_spot_px give a viewing distance of {cm:.0f} cm, outside {low:g} to {high:g}"
        )
    return Estimate(px_mm, cm)
