"""The console's pure pieces: who a visitor is at their recruiting service, which media a
phone may not play smoothly, which edits can be a new version, where a problem's line is."""

from __future__ import annotations

from pathlib import Path

from app.services.recruitment import Arrival, arrival_from
from app.services.studies import compatibility_issues, locate
from app.services.uploads import phone_warnings
from avlab_core.definition import Issue, load_definition

TUTOR = (Path(__file__).resolve().parents[2] / "examples" / "tutor" / "experiment.yaml").read_text(
    encoding="utf-8"
)


def test_arrivals_of_the_recruiting_services():
    prolific = {"PROLIFIC_PID": "p1", "STUDY_ID": "s1", "SESSION_ID": "x1"}
    assert arrival_from(prolific) == Arrival("prolific", "p1", "s1", "x1")
    mturk = {"workerId": "W", "hitId": "H", "assignmentId": "A"}
    assert arrival_from(mturk) == Arrival("mturk", "W", "H", "A")
    assert arrival_from({"id": "77"}) == Arrival("sona", "77")
    assert arrival_from({"pid": "abc"}) == Arrival(None, "abc")
    assert arrival_from({}) == Arrival(None, None)
    assert arrival_from({"PROLIFIC_PID": "x" * 300}).external_id == "x" * 128


def test_phone_warnings():
    heavy = {"height": 1080, "fps": 60.0, "video_codec": "h264", "video_profile": "High"}
    assert phone_warnings(heavy, 1000) == [
        "1080p at 60 fps H.264 High: phones may drop frames; 720p at 30 fps is safer"
    ]
    fine = {"height": 720, "fps": 30.0, "video_codec": "h264", "bitrate_kbps": 2000}
    assert phone_warnings(fine, 10**6) == []
    assert any("hevc" in w for w in phone_warnings({"video_codec": "hevc"}, 10))
    assert any("slow to load" in w for w in phone_warnings({"bitrate_kbps": 12000}, 10))
    assert any("MB" in w for w in phone_warnings({}, 80 * 1024 * 1024))


def test_a_version_keeps_what_answers_refer_to():
    old = load_definition(TUTOR)
    assert compatibility_issues(old, load_definition(TUTOR.replace("Test 1", "Test ett"))) == []
    renamed = load_definition(TUTOR.replace("- id: exit", "- id: closing", 1))
    assert [i.message for i in compatibility_issues(old, renamed)] == [
        "block 'exit' has answers and must stay"
    ]


def test_problems_without_a_line_get_the_line_of_what_they_name():
    issues = [
        Issue("blocks", None, "block 'exit' has answers and must stay"),
        Issue("blocks.preference trial happy", None, "the stimuli and conditions are fixed"),
        Issue("slug", 7, "taken"),
        Issue("", None, "nothing named"),
    ]
    lines = [i.line for i in locate(issues, TUTOR)]
    text = TUTOR.splitlines()
    assert "id: exit" in text[lines[0] - 1] and "id: preference" in text[lines[1] - 1]
    assert lines[2:] == [7, None]
