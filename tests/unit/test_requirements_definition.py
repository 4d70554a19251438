"""The server-side requirements of a definition: the session time limit
(``requirements.time_limit_minutes``, ``timed_out``) and the connection speed (``min_mbps``)."""

from __future__ import annotations

import pytest

from avlab_core.definition import load_definition
from tests.unit.test_definition import assert_issue, line_of, problems, variant


def _with(requirements: str) -> str:
    return variant(("completion:", f"requirements: {requirements}\ncompletion:"))


def test_no_limit_by_default() -> None:
    spec = load_definition(variant()).spec
    assert spec.requirements.time_limit_minutes is None
    assert spec.requirements.show_time_left is False
    assert spec.timed_out.code is None


def test_a_limit_its_time_left_and_its_page_load() -> None:
    text = variant(
        (
            "completion:",
            "requirements: {time_limit_minutes: 45, show_time_left: true}\n"
            "timed_out: {message: Time is up., code: LATE-1}\ncompletion:",
        )
    )
    spec = load_definition(text).spec
    assert spec.requirements.time_limit_minutes == 45
    assert spec.requirements.show_time_left is True
    assert (spec.timed_out.message, spec.timed_out.code) == ("Time is up.", "LATE-1")


@pytest.mark.parametrize(
    ("value", "fragment"),
    [
        ("0", "between 1 and 1440"),
        ("-5", "between 1 and 1440"),
        ("100000", "between 1 and 1440 (a day), not 100000"),
        ("2.5", "whole number of minutes"),
        ("soon", "whole number of minutes"),
        ("true", "whole number of minutes"),
    ],
)
def test_a_non_positive_or_absurd_limit_names_the_field(value: str, fragment: str) -> None:
    text = _with(f"{{time_limit_minutes: {value}}}")
    assert_issue(
        problems(text),
        "requirements.time_limit_minutes",
        line_of(text, "requirements:"),
        fragment,
    )


def test_time_left_without_a_limit_is_refused() -> None:
    text = _with("{show_time_left: true}")
    issues = problems(text)
    assert any("show_time_left needs time_limit_minutes" in i.message for i in issues), issues


def test_a_timed_out_redirect_must_be_an_address() -> None:
    text = variant(("completion:", "timed_out: {redirect_url: nowhere}\ncompletion:"))
    assert any(i.path == "timed_out.redirect_url" for i in problems(text))


# --- the connection speed: requirements.min_mbps ----------------------------------------------


def test_a_minimum_speed_and_what_happens_below_it_load() -> None:
    spec = load_definition(_with("{min_mbps: 2.5, slow_connection: refuse}")).spec
    assert (spec.requirements.min_mbps, spec.requirements.slow_connection) == (2.5, "refuse")
    default = load_definition(_with("{min_mbps: 4}")).spec.requirements
    assert default.slow_connection == "warn"


@pytest.mark.parametrize(
    ("value", "fragment"),
    [("0", "greater than 0"), ("-1", "greater than 0"), ("5000", "less than or equal to 1000")],
)
def test_a_non_positive_or_absurd_speed_names_the_field(value: str, fragment: str) -> None:
    text = _with(f"{{min_mbps: {value}}}")
    path = "requirements.min_mbps"
    assert_issue(problems(text), path, line_of(text, "requirements:"), fragment)


def test_slow_connection_without_a_minimum_is_refused() -> None:
    issues = problems(_with("{slow_connection: refuse}"))
    assert any("slow_connection needs min_mbps" in i.message for i in issues), issues


def test_a_viewing_distance_defaults_to_the_blind_spot_five_times() -> None:
    spec = load_definition(_with("{viewing_distance: {}}")).spec
    wanted = spec.requirements.viewing_distance
    assert (wanted.method, wanted.repetitions) == ("blind_spot", 5)
    assert load_definition(variant()).spec.requirements.viewing_distance is None


@pytest.mark.parametrize(
    ("value", "path", "fragment"),
    [
        ("{method: ruler}", "requirements.viewing_distance.method", "'card' or 'blind_spot'"),
        ("{repetitions: 0}", "requirements.viewing_distance.repetitions", "greater than or"),
        ("{repetitions: 11}", "requirements.viewing_distance.repetitions", "less than or equal"),
        ("{video_width_deg: 0}", "requirements.viewing_distance.video_width_deg", "greater than 0"),
        ("{video_width_deg: 91}", "requirements.viewing_distance.video_width_deg", "less than or"),
        (
            "{method: card, video_width_deg: 20}",
            "requirements.viewing_distance",
            "video_width_deg needs the viewing distance: it needs method blind_spot",
        ),
        (
            "{method: card, repetitions: 3}",
            "requirements.viewing_distance",
            "repetitions are the blind-spot sweeps: they need method blind_spot",
        ),
    ],
)
def test_a_wrong_viewing_distance_names_its_field(value: str, path: str, fragment: str) -> None:
    text = _with(f"{{viewing_distance: {value}}}")
    assert_issue(problems(text), path, line_of(text, "requirements:"), fragment)
