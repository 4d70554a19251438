"""The wheel carries everything: installed outside the checkout, it migrates and serves."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import time
import urllib.request
import zipfile
from pathlib import Path

import pytest

from tests.conftest import ROOT
from tests.e2e.conftest import free_port

pytestmark = pytest.mark.slow


def _run(*command: str | Path, **kwargs) -> subprocess.CompletedProcess:
    result = subprocess.run(
        [str(c) for c in command], capture_output=True, text=True, timeout=600, **kwargs
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return result


def test_wheel_installs_outside_the_checkout_and_serves_a_participant_page(
    tmp_path: Path, tutor_dir: Path
):
    dist = tmp_path / "dist"
    _run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", dist, ROOT)
    wheel = next(dist.glob("avlab-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    for needed in (
        "app/static/js/runner.js",
        "app/static/js/outbox.js",
        "app/templates/participant/run.html",
        "app/translations/sv.json",
        "app/migrations/env.py",
        "app/migrations/alembic.ini",
        "app/migrations/versions/0001_initial_schema.py",
        "app/examples/tutor/experiment.yaml",
    ):
        assert needed in names, needed
    # A fresh environment outside the checkout; the dependencies come from this one's
    # site-packages (a path entry: its editable-install hook is not loaded).
    venv = tmp_path / "elsewhere" / "venv"
    _run(sys.executable, "-m", "venv", venv)
    site = next((venv / "lib").glob("python*/site-packages"))
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run(venv / "bin" / "pip", "install", "--no-deps", "-q", wheel)
    work = tmp_path / "elsewhere" / "work"
    work.mkdir()
    env = {
        **{k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "DATABASE_URL")},
        "AVLAB_INSTANCE_PATH": str(work / "instance"),
        "SECRET_KEY": "w" * 40,
    }
    avlab = venv / "bin" / "avlab"
    where = _run(
        venv / "bin" / "python", "-c", "import app; print(app.__file__)", cwd=work, env=env
    )
    assert str(site) in where.stdout, where.stdout
    assert "database ready" in _run(avlab, "init-db", cwd=work, env=env).stdout
    _run(avlab, "create-user", "owner", cwd=work, env=env, input="owner password\n")
    _run(avlab, "import-experiment", tutor_dir / "experiment.yaml", cwd=work, env=env)
    links = _run(avlab, "make-participants", "tutor", "1", cwd=work, env=env).stdout
    token = links.strip().rsplit("/p/", 1)[1]
    port = free_port()
    server = subprocess.Popen(
        [str(avlab), "serve", "--port", str(port)],
        cwd=work,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 30
        while True:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/p/{token}") as page:
                    body = page.read().decode()
                break
            except OSError:
                assert server.poll() is None and time.monotonic() < deadline, "no server"
                time.sleep(0.3)
        assert 'name="csrf_token"' in body  # the consent page, from the wheel's templates
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/static/js/runner.js") as script:
            assert b"import" in script.read()
    finally:
        server.terminate()
        server.wait(timeout=10)
