"""The strict content security policy breaks nothing in Chromium: runner, talking head, console."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import Browser, Page

from tests.e2e.conftest import LiveServer, open_page, screenshot, serve_study
from tests.e2e.test_runner_media import _begin, mini_dir  # noqa: F401  (the fixture)

pytestmark = pytest.mark.e2e

# Injected through the DevTools protocol, which the page's policy does not govern.
LISTEN = """
window.__cspViolations = [];
document.addEventListener('securitypolicyviolation', (e) => {
  window.__cspViolations.push(e.violatedDirective + ' ' + e.blockedURI);
});
"""


@pytest.fixture
def csp_server(
    sqlite_template: dict[str, Any],
    tmp_path: Path,
    mini_dir: Path,  # noqa: F811
) -> Iterator[LiveServer]:
    yield from serve_study(sqlite_template, tmp_path, mini_dir / "experiment.yaml", 1)


def _violations(page: Page, console: list[str]) -> list[str]:
    found = page.evaluate("window.__cspViolations || []")
    return found + [m for m in console if "Content Security Policy" in m]


@pytest.fixture
def strict_page(browser: Browser) -> Iterator[Page]:
    """A page with the site's policy in force (the shared fixture bypasses it)."""
    yield from open_page(browser, bypass_csp=False)


def _wait_for(page: Page, expression: str, timeout_s: float = 20) -> None:
    # page.evaluate goes through DevTools, which the policy allows; wait_for_function does not.
    deadline = time.monotonic() + timeout_s
    while not page.evaluate(expression):
        assert time.monotonic() < deadline, f"timed out waiting for {expression}"
        time.sleep(0.1)


def test_runner_and_console_run_under_the_policy(csp_server: LiveServer, strict_page: Page):
    page = strict_page
    console: list[str] = []
    page.on("console", lambda m: console.append(m.text))
    page.add_init_script(LISTEN)
    response = page.goto(f"{csp_server.url}/p/{csp_server.tokens[0]}")
    assert "script-src 'self'" in response.headers["content-security-policy"]
    _begin(page, f"{csp_server.url}/p/{csp_server.tokens[0]}")
    page.wait_for_selector(".screen .head svg")
    _wait_for(page, "document.getElementById('player-audio').currentTime > 0.2")
    page.wait_for_selector("button.choice:not([disabled])", timeout=20_000)
    page.keyboard.press("1")
    page.wait_for_selector("button.choice:not([disabled])", timeout=20_000)
    screenshot(page, "11-runner-under-csp")
    assert _violations(page, console) == []
    page.goto(f"{csp_server.url}/console/login")
    page.fill("input[name=username]", "e2e")
    page.fill("input[name=password]", "e2e-password")
    page.click("button[type=submit]")
    page.wait_for_url("**/console/")
    screenshot(page, "12-console-under-csp")
    assert _violations(page, console) == []
