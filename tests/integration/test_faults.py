"""Faults under load: workers SIGKILLed, PostgreSQL stopped and started, a backup taken live.

Simulated participants (bench/participants.py) answer through the real API and keep a ledger
of every answer the server acknowledged; afterwards the database must hold each of them
exactly once, every participant must have finished, and every hash chain must verify.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import sqlalchemy as sa

from bench.participants import Behaviour, Ledger, run_crowd
from tests.conftest import DEMOGRAPHICS, ROOT, _migrate
from tests.e2e.conftest import LiveServer, free_port, serve_study

pytestmark = pytest.mark.slow
PARTICIPANTS = 12
ITEMS = 54
BRISK = Behaviour(pause_s=(0.02, 0.08), resend_share=0.05, deadline_s=180)


def start_sessions(server: LiveServer) -> None:
    """Consent and start every participant of the server (through the services)."""
    from app.extensions import db
    from app.services import participants as svc

    app = server.app()
    with app.app_context():
        for token in server.tokens:
            participant = svc.by_token(db.session, token)
            svc.give_consent(db.session, participant)
            svc.start(db.session, participant, DEMOGRAPHICS)
        db.session.remove()
        db.engine.dispose()


def stored_keys(database_url: str) -> list[str]:
    """Return every stored idempotency key (duplicates would appear twice)."""
    engine = sa.create_engine(database_url)
    with engine.connect() as conn:
        keys = list(conn.execute(sa.text("SELECT idempotency_key FROM answer")).scalars())
    engine.dispose()
    return keys


def avlab(database_url: str, *args: str, **env: str) -> subprocess.CompletedProcess:
    """Run the avlab command on a database."""
    return subprocess.run(
        [sys.executable, "-m", "app", *args],
        env={**os.environ, "DATABASE_URL": database_url, "SECRET_KEY": "x" * 40, **env},
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )


def check_run(server: LiveServer, ledger: Ledger, threads: list[threading.Thread]) -> None:
    """Wait for the crowd; check the ledger against the database and the chains."""
    for thread in threads:
        thread.join(timeout=240)
    assert not any(t.is_alive() for t in threads), "participants still running"
    assert ledger.server_errors() == {}, (ledger.statuses, _tracebacks(server))
    assert ledger.completed == len(server.tokens), (ledger.completed, ledger.errors[-5:])
    keys = stored_keys(server.database_url)
    assert len(keys) == len(set(keys)) == len(server.tokens) * ITEMS  # nothing twice
    assert ledger.acknowledged <= set(keys)  # nothing acknowledged is missing
    verified = avlab(server.database_url, "verify", "tutor")
    assert verified.returncode == 0, verified.stdout + verified.stderr


def _tracebacks(server: LiveServer) -> str:
    """Return the server log's unhandled errors (what a failed run needs to be diagnosed)."""
    if server.log is None or not server.log.exists():
        return ""
    text = server.log.read_text(errors="replace")
    start = text.find("unhandled error")
    return text[start : start + 6000] if start >= 0 else text[-3000:]


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(p) for p in path.read_text().split()] if path.exists() else []


def serve_workers(
    template: dict[str, Any], tmp_path: Path, tutor_dir: Path, workers: int
) -> Iterator[LiveServer]:
    """Serve the tutor study to PARTICIPANTS participants with gunicorn workers."""
    return serve_study(
        template,
        tmp_path,
        tutor_dir / "experiment.yaml",
        PARTICIPANTS,
        args=("--workers", str(workers)),
        env={"AVLAB_RATELIMITS": "off"},
    )


@pytest.fixture
def workers(
    database_template: dict[str, Any], tmp_path: Path, tutor_dir: Path
) -> Iterator[LiveServer]:
    yield from serve_workers(database_template, tmp_path, tutor_dir, 3)


def test_sigkill_of_every_worker_under_load_loses_and_duplicates_nothing(workers: LiveServer):
    start_sessions(workers)
    ledger, threads = run_crowd(workers.url, workers.tokens, BRISK)
    killed = 0
    for moment in (1.5, 4.0):
        time.sleep(moment)
        for pid in _children(workers.proc.pid):
            os.kill(pid, signal.SIGKILL)
            killed += 1
    assert killed >= 6
    check_run(workers, ledger, threads)
    assert ledger.errors, "the kills were not felt by any participant"


# --- PostgreSQL outage on a throwaway cluster -----------------------------------------------


@pytest.fixture
def cluster() -> Iterator[dict[str, Any]]:
    """A PostgreSQL cluster of our own on a free port (never the machine's service)."""
    bindir = Path("/usr/lib/postgresql")
    bindir = max(bindir.iterdir()) / "bin" if bindir.exists() else Path("/usr/bin")
    folder = Path(tempfile.mkdtemp(prefix="avlab-pg-"))
    shutil.chown(folder, "postgres", "postgres")
    data, port = folder / "data", free_port()

    def as_postgres(*command: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            ["runuser", "-u", "postgres", "--", *command], capture_output=True, text=True
        )

    made = as_postgres(str(bindir / "initdb"), "-D", str(data), "-A", "trust", "-U", "postgres")
    assert made.returncode == 0, made.stderr
    options = f"-p {port} -k {folder} -c listen_addresses=127.0.0.1 -c fsync=off"
    pg_ctl = [str(bindir / "pg_ctl"), "-D", str(data), "-l", str(folder / "log"), "-o", options]

    def start() -> None:
        started = as_postgres(*pg_ctl, "-w", "start")
        assert started.returncode == 0, started.stderr + (folder / "log").read_text()

    def stop() -> None:
        as_postgres(*pg_ctl, "-m", "fast", "-w", "stop")

    start()
    url = f"postgresql+psycopg://postgres@127.0.0.1:{port}/postgres"
    try:
        yield {"backend": "postgresql", "url": url, "start": start, "stop": stop}
    finally:
        stop()
        shutil.rmtree(folder, ignore_errors=True)


def test_postgresql_stopped_and_started_under_load(
    cluster: dict[str, Any], tmp_path: Path, tutor_dir: Path
):
    _migrate(cluster["url"], tmp_path)
    run = serve_workers(cluster, tmp_path, tutor_dir, 2)
    server = next(run)
    try:
        start_sessions(server)
        ledger, threads = run_crowd(server.url, server.tokens, BRISK)
        time.sleep(2)
        cluster["stop"]()
        time.sleep(4)  # participants keep answering into the outage
        cluster["start"]()
        check_run(server, ledger, threads)
        assert ledger.statuses.get(503, 0) > 0, ledger.statuses
    finally:
        run.close()


# --- a backup taken under load ---------------------------------------------------------------


def test_a_backup_taken_under_load_restores_and_verifies(
    workers: LiveServer, database_template: dict[str, Any], tmp_path: Path
):
    start_sessions(workers)
    # Slower answers (about 13 s per session), so that the backup lands mid-run even on a
    # loaded machine, where the command itself takes seconds to start.
    ledger, threads = run_crowd(workers.url, workers.tokens, Behaviour(pause_s=(0.2, 0.3)))
    out = tmp_path / "live.backup"
    for _ in range(100):  # the backup starts once the crowd has begun answering
        before = len(stored_keys(workers.database_url))
        if before:
            break
        time.sleep(0.2)
    made = avlab(workers.database_url, "backup", "--out", str(out))
    after = len(stored_keys(workers.database_url))
    assert made.returncode == 0, made.stderr
    # Started mid-run, with answers stored while it ran (on a loaded machine the crowd may
    # finish before the command does: what matters is the writes during the snapshot).
    assert 0 < before < len(workers.tokens) * ITEMS, "the backup started mid-run"
    assert before < after, "answers were stored while the backup ran"
    check_run(workers, ledger, threads)
    if database_template["backend"] == "sqlite":
        restored_url = f"sqlite:///{tmp_path / 'restored.sqlite3'}"
    else:
        restored_db = f"avlab_restore_{os.getpid()}"
        admin = sa.create_engine(
            os.environ["TEST_DATABASE_URL"].replace("postgresql://", "postgresql+psycopg://"),
            isolation_level="AUTOCOMMIT",
        )
        with admin.connect() as conn:
            conn.execute(sa.text(f"DROP DATABASE IF EXISTS {restored_db}"))
            conn.execute(sa.text(f"CREATE DATABASE {restored_db}"))
        restored_url = workers.database_url.replace("/test?", f"/{restored_db}?")
    try:
        done = avlab(restored_url, "restore", str(out), "--yes")
        assert done.returncode == 0, done.stderr
        verified = avlab(restored_url, "verify", "tutor")
        assert verified.returncode == 0, verified.stdout + verified.stderr
        restored = stored_keys(restored_url)
        assert before <= len(restored) <= after  # a snapshot taken during the command
        assert set(restored) <= set(stored_keys(workers.database_url))
    finally:
        if database_template["backend"] == "postgresql":
            with admin.connect() as conn:
                conn.execute(sa.text(f"DROP DATABASE IF EXISTS {restored_db} WITH (FORCE)"))
            admin.dispose()
