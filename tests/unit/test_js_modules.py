"""The browser modules' own tests (tests/js/*.test.mjs), run by Node's built-in test runner."""

from __future__ import annotations

import shutil
import subprocess

from tests.conftest import ROOT


def test_browser_modules_pass_their_node_tests():
    node = shutil.which("node")
    assert node, "node is missing: scripts/test-services.sh installs it"
    files = sorted(str(p) for p in (ROOT / "tests" / "js").glob("*.test.mjs"))
    assert files, "no browser module tests found"
    run = subprocess.run(
        [node, "--test", *files], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert "# fail 0" in run.stdout
