"""The runner's media paths in Chromium: a talking-head clip, a clip that fails, a second tab."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import sqlalchemy as sa
from playwright.sync_api import Page

from app.demo import make_placeholder_media
from avlab_core.definition import load_definition
from tests.conftest import ROOT
from tests.e2e.conftest import LiveServer, screenshot, serve_study

pytestmark = pytest.mark.e2e

MINI = """\
slug: media-check
title: Media check
language: en
consent: A short check of the players.
demographics: []
head_name: The tutor's animated face
media:
  head: {track: head.track.json, audio: head.m4a}
  card: {video: card.webm}
blocks:
  - id: judge
    kind: forced_choice
    prompt: Which emotion?
    choices: [{id: happy, label: Happy, key: "1"}, {id: sad, label: Sad, key: "2"}]
    trials:
      - {id: talking_head, target: head}
      - {id: video_card, target: card}
    order: {shuffle: false}
  - id: quick
    kind: forced_choice
    instructions: This one has a time limit.
    choices: [{id: happy, label: Happy, key: "1"}, {id: sad, label: Sad, key: "2"}]
    trials:
      - {id: timed, target: card}
    answer: {time_limit_s: 1}
"""


@pytest.fixture(scope="module")
def mini_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A two-trial study: a talking-head clip made by `avlab make-head-clip`, and a video."""
    folder = tmp_path_factory.mktemp("mini")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "app",
            "make-head-clip",
            str(folder / "head"),
            "--text",
            "Bra!",
            "--emotion",
            "happy",
        ],
        check=True,
        cwd=ROOT,
        capture_output=True,
    )
    (folder / "experiment.yaml").write_text(MINI, encoding="utf-8")
    make_placeholder_media(load_definition(MINI), folder, target_seconds=0.5)
    return folder


@pytest.fixture
def mini_server(
    sqlite_template: dict[str, Any], tmp_path: Path, mini_dir: Path
) -> Iterator[LiveServer]:
    """The two-trial study served on SQLite."""
    yield from serve_study(sqlite_template, tmp_path, mini_dir / "experiment.yaml", 2)


def _begin(page: Page, url: str) -> None:
    page.goto(url)
    page.click("#consent-accept")
    page.click("#demographics-submit")
    page.click("#start")
    page.click("#begin")


def _answers(server: LiveServer) -> list[Any]:
    from app.extensions import db
    from app.models import Answer, ClientEvent, Presentation

    app = server.app()
    with app.app_context():
        rows = db.session.execute(
            sa.select(Presentation.trial, Answer).join(Answer).order_by(Presentation.seq)
        ).all()
        answers = [
            (trial, a.response, a.played_to_end, a.onset_lag_ms, a.media_error) for trial, a in rows
        ]
        events = db.session.scalars(sa.select(ClientEvent.kind)).all()
        db.session.remove()
        db.engine.dispose()
    return [answers, events]


def test_talking_head_clip_plays_in_sync_and_is_logged(mini_server: LiveServer, page: Page):
    _begin(page, f"{mini_server.url}/p/{mini_server.tokens[0]}")
    page.wait_for_selector(".screen .head svg")
    # Screen readers get the name the definition gives the head.
    assert page.get_attribute(".screen .head svg", "aria-label") == "The tutor's animated face"
    # While the voice plays, the face is drawn at the audio's clock.
    page.wait_for_function("document.getElementById('player-audio').currentTime > 0.2")
    screenshot(page, "09-talking-head")
    page.wait_for_selector("button.choice:not([disabled])", timeout=20_000)
    page.keyboard.press("1")
    page.wait_for_selector("button.choice:not([disabled])", timeout=20_000)
    page.keyboard.press("2")
    # The last block's trial is not answered: its time limit runs out.
    page.click("#begin")
    page.wait_for_selector("#time-left")
    page.wait_for_selector("#complete", timeout=20_000)
    answers, events = _answers(mini_server)
    assert [a[:3] for a in answers] == [
        ("talking_head", "happy", True),
        ("video_card", "sad", True),
        ("timed", None, True),
    ]
    assert all(a[3] is not None and 0 <= a[3] < 2000 for a in answers)
    assert events == []


def test_a_clip_that_cannot_load_is_retried_reported_and_shown(mini_server: LiveServer, page: Page):
    requests: list[str] = []

    def refuse(route: Any) -> None:
        requests.append(route.request.url)
        route.abort()

    # Every request for the video clip fails, whatever the retry suffix.
    page.route("**/media/*.webm*", refuse)
    _begin(page, f"{mini_server.url}/p/{mini_server.tokens[1]}")
    page.wait_for_selector("button.choice:not([disabled])", timeout=20_000)
    page.keyboard.press("1")
    problem = page.wait_for_selector("#media-problem", timeout=30_000)
    assert "could not be played" in problem.inner_text()
    screenshot(page, "10-media-problem")
    assert len(requests) >= 3, "the clip was retried"
    # The problem does not block the session: it is answered with the failure on record.
    page.wait_for_selector("button.choice:not([disabled])")
    page.keyboard.press("2")
    page.click("#begin")
    page.wait_for_selector("#complete", timeout=30_000)
    answers, events = _answers(mini_server)
    assert answers[1][0] == "video_card" and answers[1][2] is False
    assert answers[1][4], "the media error is stored with the answer"
    assert "media_error" in events and "media_retry" in events


def test_a_second_tab_is_stopped(mini_server: LiveServer, page: Page):
    url = f"{mini_server.url}/p/{mini_server.tokens[0]}"
    page.goto(url)
    page.click("#consent-accept")
    page.click("#demographics-submit")
    page.wait_for_selector("#start")
    second = page.context.new_page()
    second.goto(url)
    second.wait_for_selector("#other-tab")
    assert "another tab" in second.inner_text("#other-tab")
    # The refusal is logged (sent from the refusing tab's event queue).
    for _ in range(50):
        if "second_tab" in _answers(mini_server)[1]:
            break
        second.wait_for_timeout(200)
    assert "second_tab" in _answers(mini_server)[1]
    second.close()
