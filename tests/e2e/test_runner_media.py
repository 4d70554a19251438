"""The runner's media paths in Chromium: a talking-head clip, a clip that fails, a second tab."""

from __future__ import annotations

import csv
import subprocess
import sys
import wave
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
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
  learner: {audio: learner.wav}
  card: {video: card.webm}
blocks:
  - id: judge
    kind: forced_choice
    prompt: Which emotion?
    choices: [{id: happy, label: Happy, key: "1"}, {id: sad, label: Sad, key: "2"}]
    trials:
      - {id: talking_head, context: [learner], target: head}
      - {id: video_card, target: card}
    order: {shuffle: false}
    answer: {replays: 1}
  - id: quick
    kind: forced_choice
    instructions: This one has a time limit.
    choices: [{id: happy, label: Happy, key: "1"}, {id: sad, label: Sad, key: "2"}]
    trials:
      - {id: timed, target: card}
    answer: {time_limit_s: 1}
"""


def _write_tone(path: Path, *, seconds: float, rate: int = 16_000) -> None:
    """Write a quiet 220 Hz tone as 16-bit mono WAV (the learner's turn stands in for speech)."""
    t = np.arange(int(seconds * rate)) / rate
    samples = (0.2 * 32767 * np.sin(2 * np.pi * 220 * t)).astype("<i2")
    with wave.open(str(path), "wb") as out:
        out.setnchannels(1)
        out.setsampwidth(2)
        out.setframerate(rate)
        out.writeframes(samples.tobytes())


@pytest.fixture(scope="module")
def mini_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A two-trial study: the learner's audio, then a talking-head clip made by
    `avlab make-head-clip`; and a video."""
    folder = tmp_path_factory.mktemp("mini")
    _write_tone(folder / "learner.wav", seconds=2.0)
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


def _playback_rows(server: LiveServer, out: Path) -> tuple[list[int | None], list[dict[str, str]]]:
    """Return the answers' stalls in plan order and the rows of the export's playback.csv."""
    from app.export import write_export
    from app.extensions import db
    from app.models import Answer, Experiment, Presentation

    app = server.app()
    with app.app_context():
        stalls = list(
            db.session.scalars(
                sa.select(Answer.stalls).join(Presentation).order_by(Presentation.seq)
            )
        )
        write_export(db.session, db.session.scalars(sa.select(Experiment)).one(), out)
        db.session.remove()
        db.engine.dispose()
    with open(out / "playback.csv", encoding="utf-8", newline="") as fh:
        return stalls, list(csv.DictReader(fh))


# A stall of the learner's turn (the context clip): the element waits for data, then plays
# on. Clips play from memory (preloaded), so no network throttling stalls them; the events
# the browser would send are what the runner listens to.
STALL_CONTEXT = """async () => {
  const audio = document.getElementById('player-audio');
  audio.dispatchEvent(new Event('waiting'));
  await new Promise((r) => setTimeout(r, 250));
  audio.dispatchEvent(new Event('playing'));
}"""

# Samples, every 100 ms while the learner's audio plays (media play from blob URLs: the clip
# is told by its duration), what is on the screen: the black panel or the head, and the head's
# drawn pose (the transform of the group that nods and turns).
SAMPLE_LEARNER_TURN = """async (seconds) => {
  const audio = document.getElementById('player-audio');
  const shots = [];
  for (let k = 0; k < 8; k++) {
    const svg = document.querySelector('.screen .head svg');
    shots.push({
      learner: Math.abs(audio.duration - seconds) < 0.05 && !audio.paused,
      panel: document.querySelector('.screen .listening') !== null,
      head: svg !== null && svg.getBoundingClientRect().height > 100,
      pose: svg ? svg.querySelector(':scope > g').getAttribute('transform') : null,
    });
    await new Promise((r) => setTimeout(r, 100));
  }
  return shots;
}"""

PLAYING = (
    "(s) => { const a = document.getElementById('player-audio');"
    " return Math.abs(a.duration - s) < 0.05 && a.currentTime > 0.1 && !a.paused; }"
)


def test_talking_head_clip_plays_in_sync_and_is_logged(
    mini_server: LiveServer, page: Page, tmp_path: Path
):
    token = mini_server.tokens[0]
    _begin(page, f"{mini_server.url}/p/{token}")
    doc = page.request.get(f"{mini_server.url}/api/session", headers={"X-Avlab-Token": token})
    learner, target = doc.json()["items"][0]["clips"]
    assert (learner["type"], target["type"]) == ("audio", "head")
    assert abs(learner["duration_s"] - target["duration_s"]) > 0.3
    # The learner's turn: the tutor's face stays on screen and listens (it moves), no panel.
    page.wait_for_function(PLAYING, arg=learner["duration_s"])
    screenshot(page, "09-talking-head-listening")
    shots = page.evaluate(SAMPLE_LEARNER_TURN, learner["duration_s"])
    assert all(s["learner"] for s in shots), shots
    assert not any(s["panel"] for s in shots) and all(s["head"] for s in shots)
    assert len({s["pose"] for s in shots}) >= 4, shots  # idle motion, not a still picture
    page.evaluate(STALL_CONTEXT)
    page.wait_for_function(PLAYING, arg=target["duration_s"])
    # Screen readers get the name the definition gives the head.
    assert page.get_attribute(".screen .head svg", "aria-label") == "The tutor's animated face"
    # While the voice plays, the face is drawn at the audio's clock.
    page.wait_for_function("document.getElementById('player-audio').currentTime > 0.2")
    screenshot(page, "09-talking-head")
    page.wait_for_selector("button.choice:not([disabled])", timeout=20_000)
    page.keyboard.press("1")
    page.wait_for_selector("button.choice:not([disabled])", timeout=20_000)
    # The video is replayed once before the answer: both plays are logged.
    page.click("#replay")  # disabled at once, until the replay has played
    page.wait_for_function("!document.getElementById('replay').disabled")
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
    # Every clip is logged, the context clip's stall counted (issue 19: it was lost).
    stalls, rows = _playback_rows(mini_server, tmp_path / "out")
    assert stalls[0] == 1
    first = [r for r in rows if r["trial"] == "talking_head"]
    assert [(r["clip"], r["role"], r["stalls"]) for r in first] == [
        ("learner", "context", "1"),
        ("head", "target", "0"),
    ]
    assert float(first[0]["stalled_ms"]) >= 200
    assert all(r["played_to_end"] == "true" and r["onset_lag_ms"] for r in first)
    assert [(r["trial"], r["role"], r["play"], r["played_to_end"]) for r in rows[2:]] == [
        ("video_card", "target", "1", "true"),
        ("video_card", "target", "2", "true"),  # the replay the participant asked for
        ("timed", "target", "1", "true"),
    ]
    assert all(r["play"] == "1" for r in first)


def test_a_clip_that_cannot_load_is_retried_reported_and_shown(
    mini_server: LiveServer, page: Page, tmp_path: Path
):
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
    # The failed clip's own entry has its error (playback.csv), the others none.
    _, rows = _playback_rows(mini_server, tmp_path / "out")
    card = [r for r in rows if r["trial"] == "video_card"]
    assert [(r["role"], r["played_to_end"]) for r in card] == [("target", "false")]
    assert card[0]["error"].startswith("media error")
    assert all(not r["error"] for r in rows if r["trial"] == "talking_head")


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
