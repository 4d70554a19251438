"""The viewing-distance estimate's arithmetic and the check of the browser's measures
(``avlab_core.viewing_distance``), on plain values."""

from __future__ import annotations

import math

import pytest

from avlab_core.viewing_distance import (
    MeasureInvalid,
    degrees_to_px,
    distance_cm,
    estimate,
    px_per_mm,
)


def test_a_card_of_its_real_width_at_96_dpi_gives_96_px_per_inch() -> None:
    # 85.60 mm is 3.370 inches: at 96 CSS px per inch, 323.5 px.
    assert px_per_mm(85.6 * 96 / 25.4) == pytest.approx(96 / 25.4)


def test_a_dot_at_the_blind_spot_angle_gives_the_distance() -> None:
    # At 50 cm the blind spot (13.5 deg) is 500 * tan(13.5 deg) = 120.0 mm from fixation.
    px_mm = 4.0
    at_50 = 500 * math.tan(math.radians(13.5)) * px_mm
    assert distance_cm([at_50], px_mm) == pytest.approx(50.0)
    # The sweeps' estimates are averaged: 40 and 60 cm give 50.
    sweeps = [
        400 * math.tan(math.radians(13.5)) * px_mm,
        600 * math.tan(math.radians(13.5)) * px_mm,
    ]
    assert distance_cm(sweeps, px_mm) == pytest.approx(50.0)


def test_degrees_become_pixels_at_the_measured_distance() -> None:
    # 1 degree at 57.3 cm is 10 mm (the rule of thumb), 40 px at 4 px per mm.
    assert degrees_to_px(1.0, 4.0, 57.29) == pytest.approx(40.0, abs=0.01)
    assert degrees_to_px(10.0, 4.0, 60.0) == pytest.approx(2 * 600 * math.tan(math.radians(5)) * 4)


def test_the_estimate_of_the_card_alone_has_no_distance() -> None:
    found = estimate({"card_width_px": 342.4}, "card", 5)
    assert found.px_per_mm == pytest.approx(4.0) and found.viewing_distance_cm is None


def test_the_estimate_of_the_blind_spot_is_the_mean_of_its_sweeps() -> None:
    sweep = 500 * math.tan(math.radians(13.5)) * 4.0
    found = estimate({"card_width_px": 342.4, "blind_spot_px": [sweep] * 3}, "blind_spot", 3)
    assert found.viewing_distance_cm == pytest.approx(50.0)


@pytest.mark.parametrize(
    ("body", "fragment"),
    [
        ({}, "card_width_px must be a number of CSS pixels"),
        ({"card_width_px": "wide"}, "card_width_px must be a number"),
        ({"card_width_px": True}, "card_width_px must be a number"),
        ({"card_width_px": 0}, "card_width_px must be more than 0"),
        ({"card_width_px": 30}, "gives 0.35 pixels per mm, outside 1 to 20"),
        ({"card_width_px": 342.4}, "blind_spot_px must be a list of 2 distances"),
        ({"card_width_px": 342.4, "blind_spot_px": [400]}, "a list of 2 distances"),
        ({"card_width_px": 342.4, "blind_spot_px": [400, -3]}, "blind_spot_px[1] must be more"),
        ({"card_width_px": 342.4, "blind_spot_px": [10, 10]}, "distance of 1 cm, outside 10"),
    ],
)
def test_bad_measures_are_refused_naming_the_field(body: dict, fragment: str) -> None:
    with pytest.raises(MeasureInvalid) as raised:
        estimate(body, "blind_spot", 2)
    assert fragment in str(raised.value)
