"""End-to-end fixtures: `avlab serve` in a subprocess on a real database, headless Chromium."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, Page, sync_playwright

from bench.participants import Behaviour, Ledger, run_participant
from synthesis.render import CHROMIUM, CHROMIUM_ARGS
from tests.conftest import PLAYED_EVENTS, ROOT, database_url_for

ARTIFACTS = ROOT / "test-artifacts"


def free_port() -> int:
    """Return a TCP port that is free on the loopback interface."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    """Headless Chromium (Debian's), driven by Playwright.

    Module scope: Playwright's sync API runs an event loop while it is open, and other test
    modules (tests/synthesis) start their own; one open across the session would collide.
    """
    if not Path(CHROMIUM).exists():
        raise RuntimeError(f"{CHROMIUM} is missing: apt-get install chromium (.ci/run does)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS))
        yield b
        b.close()


@dataclass
class LiveServer:
    """A running `avlab serve` with the tutor study imported."""

    url: str
    database_url: str
    media_folder: Path
    tokens: list[str]
    proc: Any = None  # the `avlab serve` process
    log: Path | None = None  # its standard output and error

    def app(self) -> Any:
        """Return an app object on the server's database (for checks from the test)."""
        from app import create_app

        return create_app(
            {
                "TESTING": True,
                "SECRET_KEY": "e2e",
                "SQLALCHEMY_DATABASE_URI": self.database_url,
                "MEDIA_FOLDER": str(self.media_folder),
            }
        )


# Answers sent through the API in place of trials the browser runs once elsewhere: at once,
# each sent once, with the playback log of a target that played to its end (as the runner
# sends it), so that the export's checks of response times and playback hold for them too.
API_ANSWERS = Behaviour(
    pause_s=(0.0, 0.0),
    resend_share=0.0,
    deadline_s=60.0,
    playback={"onset_lag_ms": 12.5, "played_to_end": True, "stalls": 0, "events": PLAYED_EVENTS},
)


def answer_through_api(server: LiveServer, token: str, count: int) -> None:
    """Answer a started participant's next ``count`` unanswered items through the participant
    JSON API, in plan order (``bench.participants``: forced choices and pairs at random).

    The page showing the participant must be reloaded afterwards: the runner resumes at the
    first unanswered item.
    """
    ledger = Ledger()
    run_participant(server.url, token, ledger, replace(API_ANSWERS, max_answers=count))
    assert not ledger.errors, ledger.errors
    assert len(ledger.acknowledged) == count, f"{len(ledger.acknowledged)} of {count} stored"


def serve_study(
    template: dict[str, Any],
    tmp_path: Path,
    definition: Path | None,
    n: int,
    *,
    args: tuple[str, ...] = (),
    env: dict[str, str] | None = None,
) -> Iterator[LiveServer]:
    """Import a study with n participants on a fresh database, serve it, stop it after.

    With ``definition`` None, the instance has its first account (``e2e``, the administrator,
    as ``avlab create-user`` makes it) and no study.

    ``args`` go to `avlab serve` (``--workers 3``...), ``env`` to its environment.
    """
    from app.extensions import db
    from app.media import MediaStore
    from app.services.accounts import create_user
    from app.services.experiments import import_experiment
    from app.services.participants import create_participants

    database_url = database_url_for(template, tmp_path)
    instance = tmp_path / "instance"
    media = instance / "media"
    server = LiveServer("", database_url, media, [])
    app = server.app()
    with app.app_context():
        owner = create_user(db.session, "e2e", "e2e-password")
        if definition is not None:
            experiment = import_experiment(
                db.session, definition, owner=owner, store=MediaStore(media)
            ).experiment
            server.tokens = [p.token for p in create_participants(db.session, experiment, n)]
        db.session.remove()
        db.engine.dispose()
    from app.keys import key_environment

    port = free_port()
    env = {
        **os.environ,
        "AVLAB_INSTANCE_PATH": str(instance),
        "DATABASE_URL": database_url,
        "SECRET_KEY": "e2e-secret",
        # The server chains under the test process's keys: tests start sessions and verify
        # chains in-process too.
        "AVLAB_INTEGRITY_KEY": key_environment(app.extensions["avlab_keyring"]),
        **(env or {}),
    }
    log = open(tmp_path / "server.log", "w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "serve", "--host", "127.0.0.1", "--port", str(port), *args],
        env=env,
        stdout=log,
        stderr=log,
        cwd=ROOT,
    )
    server.url = f"http://127.0.0.1:{port}"
    server.proc, server.log = proc, tmp_path / "server.log"
    deadline = time.monotonic() + 30
    while True:
        try:
            with urllib.request.urlopen(f"{server.url}/healthz", timeout=1) as r:
                if r.status == 200:
                    break
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                log.close()
                raise RuntimeError(
                    "avlab serve did not start:\n" + (tmp_path / "server.log").read_text()
                ) from None
            time.sleep(0.2)
    try:
        yield server
    finally:
        proc.terminate()
        proc.wait(timeout=10)
        log.close()


@pytest.fixture
def live_server(
    database_template: dict[str, Any], tmp_path: Path, tutor_dir: Path
) -> Iterator[LiveServer]:
    """The tutor study with 3 participants on the current backend, served by waitress."""
    yield from serve_study(database_template, tmp_path, tutor_dir / "experiment.yaml", 3)


@pytest.fixture
def full_live_server(
    production_template: dict[str, Any], tmp_path: Path, tutor_full_dir: Path
) -> Iterator[LiveServer]:
    """The shipped tutor study as it is (hearing check included), on PostgreSQL when configured.

    The whole study runs in a browser once (the keyboard run covers SQLite); what differs
    between the backends is tested without a browser.
    """
    yield from serve_study(production_template, tmp_path, tutor_full_dir / "experiment.yaml", 3)


@pytest.fixture
def sqlite_live_server(
    sqlite_template: dict[str, Any], tmp_path: Path, tutor_dir: Path
) -> Iterator[LiveServer]:
    """The tutor study served on SQLite only (for browser behaviour, not the database)."""
    yield from serve_study(sqlite_template, tmp_path, tutor_dir / "experiment.yaml", 3)


def open_page(browser: Browser, *, bypass_csp: bool = True, **options: Any) -> Iterator[Page]:
    """Yield a fresh browser context's page (desktop 1000 x 820 unless ``options`` say
    otherwise); errors in the page fail the test."""
    options.setdefault("viewport", {"width": 1000, "height": 820})
    context = browser.new_context(locale="sv-SE", bypass_csp=bypass_csp, **options)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.set_default_timeout(20_000)
    yield page
    context.close()
    assert not errors, f"errors in the page: {errors}"


@pytest.fixture
def page(browser: Browser) -> Iterator[Page]:
    """A fresh browser context and page; console errors fail the test.

    It bypasses the content security policy: Playwright's wait_for_function evaluates
    strings, which the pages' strict policy forbids; tests/e2e/test_csp.py runs the pages
    with the policy in force.
    """
    yield from open_page(browser)


@pytest.fixture
def phone_page(browser: Browser) -> Iterator[Page]:
    """A phone: 390 x 844 CSS pixels, touch only, mobile."""
    yield from open_page(
        browser,
        viewport={"width": 390, "height": 844},
        has_touch=True,
        is_mobile=True,
        device_scale_factor=2,
    )


def screenshot(page: Page, name: str) -> Path:
    """Save a screenshot under test-artifacts/screenshots/ (for people to look at)."""
    folder = ARTIFACTS / "screenshots"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.png"
    page.screenshot(path=str(path), full_page=True)
    return path


def assert_accessible(page: Page, what: str) -> None:
    """Run axe-core (WCAG 2.1 A and AA rules) on the page as it is; fail naming each problem."""
    from axe_playwright_python.sync_playwright import Axe

    results = Axe().run(
        page, options={"runOnly": {"type": "tag", "values": ["wcag2a", "wcag2aa", "wcag21aa"]}}
    )
    problems = [
        f"{v['id']} ({v['impact']}): {v['help']} at {[n['target'] for n in v['nodes']][:3]}"
        for v in results.response["violations"]
    ]
    assert not problems, f"{what}: " + "; ".join(problems)
