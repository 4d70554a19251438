"""Run the browser modules' Node tests (node --test, no build step, no dependencies)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

JS_TESTS = Path(__file__).resolve().parent.parent / "js"


def test_outbox_node_tests_pass():
    node = shutil.which("node")
    assert node, "node is needed for the browser modules' tests (apt-get install nodejs)"
    result = subprocess.run(
        [node, "--test", *sorted(str(p) for p in JS_TESTS.glob("*.test.mjs"))],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
