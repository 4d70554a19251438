"""The requirement pages in headless Chromium: the viewing-distance estimate (card and blind
spot), the connection-speed check (warn and refuse, the connection throttled through the
DevTools protocol) and the session time limit (Prolific's timed-out code); what is stored
and exported.

One browser run per study: a Prolific participant of a study asking for all three at a
desktop's 1280 px (reduced motion: the participant moves the blind-spot dot), and a phone
(390 px) meeting a refusing speed check and the sweeping dot, tapped.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from datetime import timedelta
from pathlib import Path
from typing import Any

import pytest
import sqlalchemy as sa
from playwright.sync_api import Browser, Page

from app.demo import make_placeholder_media
from avlab_core.definition import load_definition
from tests.e2e.conftest import LiveServer, assert_accessible, open_page, screenshot, serve_study
from tests.e2e.test_checks import export, wait_phase, with_db

pytestmark = pytest.mark.e2e

STUDY = """\
slug: {slug}
title: Requirements
language: en
consent: A short study of the requirement pages.
demographics: []
requirements:
{requirements}
timed_out: {{message: The time for this study is over., code: LATE-1}}
factors:
  emotion: {{levels: [happy, sad]}}
media:
  clip_{{emotion}}: {{for_each: [emotion], video: "media/clip_{{emotion}}.webm"}}
blocks:
  - id: judge
    kind: forced_choice
    title: Emotions
    choices: [{{id: happy, label: Happy, key: "1"}}, {{id: sad, label: Sad, key: "2"}}]
    trials:
      - {{id: t1, levels: {{emotion: happy}}, target: clip_happy}}
      - {{id: t2, levels: {{emotion: sad}}, target: clip_sad}}
    order: {{shuffle: false}}
completion: {{code: DONE-1}}
"""
DESKTOP = """\
  viewing_distance: {method: blind_spot, repetitions: 5, video_width_deg: 20}
  time_limit_minutes: 30
  show_time_left: true
  min_mbps: 1
  slow_connection: warn"""
PHONE = """\
  viewing_distance: {method: blind_spot, repetitions: 2}
  min_mbps: 1
  slow_connection: refuse"""
# 50 kB/s is 0.4 Mb/s, below the studies' 1 Mb/s. Unthrottled, localhost gives about 4 Mb/s
# on the phone study's 21 kB clip (measured: the time is mostly the request's, not the bytes').
SLOW = {"offline": False, "latency": 0, "downloadThroughput": 50_000, "uploadThroughput": -1}
FAST = {"offline": False, "latency": 0, "downloadThroughput": -1, "uploadThroughput": -1}
PROLIFIC_BACK = "https://app.prolific.com/submissions/complete?cc=TIMED-OUT-P"
# Tells the test every phase the runner's page shows (body's data-phase), in order.
WATCH_PHASES = """
new MutationObserver(() => {
  const phase = document.body && document.body.dataset.phase;
  if (phase && phase !== window.lastPhase) { window.lastPhase = phase; window.phaseShown(phase); }
}).observe(document, { attributes: true, subtree: true, attributeFilter: ["data-phase"] });
"""
# The dot's centre's distance from the square's centre, in CSS px, as the page shows it.
DOT_FROM_SQUARE = """() => {
  const centre = (id) => { const r = document.getElementById(id).getBoundingClientRect();
    return r.left + r.width / 2; };
  return centre("spot-square") - centre("spot-dot");
}"""
CARD_MM = 85.6
TAN = math.tan(math.radians(13.5))


def study_dir(
    tmp_path_factory: pytest.TempPathFactory, slug: str, requirements: str, seconds: float
) -> Path:
    """A study with these requirements and two placeholder videos of ``seconds``."""
    folder = tmp_path_factory.mktemp(slug)
    text = STUDY.format(slug=slug, requirements=requirements)
    (folder / "experiment.yaml").write_text(text, encoding="utf-8")
    make_placeholder_media(load_definition(text), folder, target_seconds=seconds)
    return folder


@pytest.fixture(scope="module")
def desktop_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return study_dir(tmp_path_factory, "needs", DESKTOP, 0.4)


@pytest.fixture(scope="module")
def phone_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return study_dir(tmp_path_factory, "needs-phone", PHONE, 2.0)  # no trial played


def open_link(server: LiveServer) -> str:
    """Open the study with an open link and Prolific's timed-out code; return the link."""
    from app.models import Experiment
    from app.services.participants import create_recruitment_link
    from app.services.recruitment import save_settings, set_open

    def make(session: Any) -> str:
        experiment = session.scalar(sa.select(Experiment))
        set_open(session, experiment, True, actor=None)
        save_settings(session, experiment, {"prolific.timedout_code": "TIMED-OUT-P"}, actor=None)
        return create_recruitment_link(session, experiment).token

    return f"{server.url}/join/{with_db(server, make)}"


_CDP: dict[int, Any] = {}


def throttle(page: Page, conditions: dict[str, Any]) -> None:
    """Emulate a connection of these conditions for the page (Chromium's DevTools), on one
    DevTools session per page (each session keeps its own emulation)."""
    if id(page) not in _CDP:
        _CDP[id(page)] = page.context.new_cdp_session(page)
        _CDP[id(page)].send("Network.enable")
    _CDP[id(page)].send("Network.emulateNetworkConditions", conditions)


@pytest.fixture
def desktop_server(
    sqlite_template: dict[str, Any], tmp_path: Path, desktop_dir: Path
) -> Iterator[LiveServer]:
    yield from serve_study(sqlite_template, tmp_path, desktop_dir / "experiment.yaml", 1)


@pytest.fixture
def phone_server(
    sqlite_template: dict[str, Any], tmp_path: Path, phone_dir: Path
) -> Iterator[LiveServer]:
    yield from serve_study(sqlite_template, tmp_path, phone_dir / "experiment.yaml", 1)


@pytest.fixture
def desktop(browser: Browser) -> Iterator[Page]:
    """A desktop 1280 px wide asking for reduced motion: the participant moves the blind-spot
    dot (the left arrow key), so the test knows each sweep's distance exactly."""
    yield from open_page(browser, viewport={"width": 1280, "height": 860}, reduced_motion="reduce")


def arrive(page: Page, link: str) -> None:
    """Arrive from Prolific through the open link, consent; the runner's page loads slowly."""
    page.goto(f"{link}?PROLIFIC_PID=5f00aa11&STUDY_ID=study77&SESSION_ID=sess99")
    page.click("#consent-accept")
    throttle(page, SLOW)
    page.click("#demographics-submit")


def resize_card(page: Page, presses: int) -> int:
    """Widen the card by ``presses`` arrow-key steps of the slider; return its width (px)."""
    page.wait_for_selector("#viewing-card")
    start = int(page.get_attribute("#card-size", "value") or "0")
    page.focus("#card-size")
    for _ in range(presses):
        page.keyboard.press("ArrowRight")
    width = int(page.get_attribute("#viewing-card-image", "data-width-px") or "0")
    assert width == start + presses
    return width


def verdicts(events: list[dict[str, str]]) -> list[str]:
    """Return the verdicts of the connection-speed events of events.csv, in order."""
    return [json.loads(e["detail"])["verdict"] for e in events if e["kind"] == "connection_speed"]


def wait_for_measures(server: LiveServer, n: int) -> None:
    """Wait until the server has stored ``n`` connection-speed measures."""
    from app.models import ClientEvent

    def count(session: Any) -> int:
        query = sa.select(sa.func.count()).where(ClientEvent.kind == "connection_speed")
        return session.scalar(query.select_from(ClientEvent))

    for _ in range(100):
        if with_db(server, count) >= n:
            return
        time.sleep(0.1)
    raise AssertionError(f"fewer than {n} connection-speed measures stored")


def participant_rows(server: LiveServer, out: Path) -> tuple[dict[str, str], list[dict[str, str]]]:
    files = export(server, out)
    (row,) = files["participants.csv"]
    return row, files["events.csv"]


def test_a_desktop_participant_measures_distance_is_warned_and_runs_out_of_time(
    desktop_server: LiveServer, desktop: Page, tmp_path: Path
):
    page = desktop
    phases: list[str] = []
    page.expose_function("phaseShown", phases.append)
    page.add_init_script(WATCH_PHASES)
    page.route("https://app.prolific.com/**", lambda r: r.fulfill(body="Prolific", status=200))
    arrive(page, open_link(desktop_server))

    # The speed check, throttled far below 1 Mb/s: a warning, and the participant goes on.
    page.wait_for_selector("#speed-slow")
    text = page.inner_text("#speed-slow")
    assert "this study's clips need 1 Mb/s" in text, text
    screenshot(page, "requirement-1280-speed-warn")
    throttle(page, FAST)
    page.click("#speed-continue")
    page.click("#start")

    # The card: 20 arrow presses wider than its 96-dpi start.
    width = resize_card(page, 20)
    assert page.is_visible("label[for=card-size]")
    screenshot(page, "requirement-1280-card")
    assert_accessible(page, "the card page")
    page.click("#card-done")

    # The blind spot, five sweeps: the dot starts 20 mm from the square and each press of the
    # left arrow moves it 2 mm more, so a sweep stopped after k presses is 20 + 2k mm.
    page.wait_for_selector("#viewing-blind-spot")
    assert "look only at the black square" in page.inner_text("#spot-text")
    presses = [36, 38, 40, 42, 44]
    for i, k in enumerate(presses):
        page.click("#spot-start")
        for _ in range(k):
            page.keyboard.press("ArrowLeft")
        if i == 2:
            screenshot(page, "requirement-1280-blind-spot")
            assert_accessible(page, "the blind-spot page")
        page.keyboard.press("Space")  # on the focused "It vanished": recorded once
        if i < 4:  # after the fifth the page goes on
            assert page.inner_text("#spot-progress") == f"{i + 1} of 5 done"

    # Then the study, with the minutes left shown; the first trial is answered in time. Its
    # video is 20 degrees wide at the distance the sweeps gave.
    wait_phase(page, "intro")
    assert page.inner_text("#time-left") == "30 min left"
    page.click("#begin")
    wait_phase(page, "trial")
    page.wait_for_selector("button.choice:not([disabled])", timeout=30_000)
    px_mm = width / CARD_MM
    mean_mm = sum(20 + 2 * k for k in presses) / len(presses)
    wide = 2 * (mean_mm / TAN) * math.tan(math.radians(10)) * px_mm  # 20 deg across, in px
    box = page.locator("#screen").bounding_box()
    assert box and abs(box["width"] - wide) < 0.6 and abs(box["height"] - wide * 3 / 4) < 0.6
    screenshot(page, "requirement-1280-trial-20-degrees")
    first = page.get_attribute("body", "data-seq")
    page.click("button.choice[data-choice='happy']")
    page.wait_for_function("(s) => document.body.dataset.seq !== s", arg=first)

    # Half an hour later (the session's stored start moved back): the next answer is refused.
    from app.models import Participant

    def later(session: Any) -> None:
        participant = session.scalar(
            sa.select(Participant).where(Participant.recruitment == "prolific")
        )
        participant.started_at -= timedelta(minutes=31)
        session.commit()

    wait_phase(page, "trial")
    page.wait_for_selector("button.choice:not([disabled])", timeout=30_000)
    page.wait_for_function("document.querySelector('#save-status').dataset.pending === '0'")
    with_db(desktop_server, later)
    refused: list[int] = []
    page.on("response", lambda r: r.url.endswith("/api/answers") and refused.append(r.status))
    page.click("button.choice[data-choice='sad']")
    page.wait_for_selector("#timed-out")
    # Read at once: the page goes on to Prolific 3 seconds after it shows.
    shown = page.evaluate(
        """() => [document.querySelector('#timed-out h1').textContent,
                  document.querySelector('#timed-out-code').textContent,
                  document.querySelector('#time-left') === null]"""
    )
    screenshot(page, "requirement-1280-timed-out")
    assert 410 in refused
    assert shown == ["The time is over", "TIMED-OUT-P", True]  # Prolific's code, not LATE-1
    # The refused answer was the last trial's: the runner stays on the time-over page (it
    # once went on to "Thank you! All your answers are saved") until it sends the participant
    # back to Prolific.
    page.wait_for_url(PROLIFIC_BACK, timeout=10_000)
    assert phases[-1] == "timed-out", phases

    row, events = participant_rows(desktop_server, tmp_path / "export")
    assert row["status"] == "timed_out" and row["recruitment"] == "prolific"
    assert row["px_per_mm"] == f"{round(px_mm, 3):g}"
    assert abs(float(row["viewing_distance_cm"]) - mean_mm / TAN / 10) < 0.05
    (measured,) = [e for e in events if e["kind"] == "viewing_distance"]
    detail = json.loads(measured["detail"])
    assert detail["card_width_px"] == width and detail["method"] == "blind_spot"
    assert [round(px / px_mm, 1) for px in detail["blind_spot_px"]] == [20 + 2 * k for k in presses]
    assert verdicts(events) == ["slow"]
    (size,) = [json.loads(e["detail"]) for e in events if e["kind"] == "video_size"]
    assert size["fits"] is True and abs(size["px"] - wide) < 0.06 and size["video_width_deg"] == 20


def test_a_phone_is_refused_until_its_connection_is_fast_then_taps_the_sweeping_dot(
    phone_server: LiveServer, phone_page: Page, tmp_path: Path
):
    page = phone_page
    arrive(page, open_link(phone_server))
    page.wait_for_selector("#speed-slow")
    text = page.inner_text("#speed-slow")
    assert "needs a connection of at least 1 Mb/s" in text, text
    assert not page.is_visible("#speed-continue")
    screenshot(page, "requirement-390-speed-refuse")
    page.click("#speed-again")  # still slow: refused again
    wait_for_measures(phone_server, 2)
    page.wait_for_selector("#speed-slow")
    throttle(page, FAST)
    page.click("#speed-again")
    page.wait_for_selector("#start")
    page.tap("#start")

    # The card stands upright on a narrow screen.
    width = resize_card(page, 10)
    box = page.locator("#viewing-card-image").bounding_box()
    assert box and box["height"] > box["width"] and box["width"] <= 390
    screenshot(page, "requirement-390-card")
    page.tap("#card-done")

    # The dot sweeps by itself. Left alone it reaches the edge of a phone's screen (about
    # 8 cm from the square): that sweep is void and taken again.
    page.wait_for_selector("#viewing-blind-spot")
    assert "tap “It vanished” the moment it disappears" in page.inner_text("#spot-text")
    page.tap("#spot-start")
    page.wait_for_selector("#spot-edge", state="visible", timeout=10_000)
    assert page.inner_text("#spot-progress") == "0 of 2 done"
    screenshot(page, "requirement-390-blind-spot-edge")
    seen = []
    for _ in range(2):
        page.tap("#spot-start")
        page.wait_for_timeout(500)  # 20 mm more at 40 mm/s: 40 mm from the square
        seen.append(page.evaluate(DOT_FROM_SQUARE))
        page.tap("#spot-vanished")
    wait_phase(page, "intro")

    row, events = participant_rows(phone_server, tmp_path / "export")
    px_mm = width / CARD_MM
    assert row["px_per_mm"] == f"{round(px_mm, 3):g}"
    (measured,) = [e for e in events if e["kind"] == "viewing_distance"]
    recorded = json.loads(measured["detail"])["blind_spot_px"]
    # Recorded where the dot was at the tap: a little farther than when the test looked.
    assert all(0 <= r - s < 60 for r, s in zip(recorded, seen, strict=True)), (recorded, seen)
    mean_mm = sum(recorded) / len(recorded) / px_mm
    assert abs(float(row["viewing_distance_cm"]) - mean_mm / TAN / 10) < 0.05
    assert verdicts(events) == ["slow", "slow", "ok"]
