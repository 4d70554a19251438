"""Online backups and restores of the database, while the server keeps answering.

SQLite: the online backup API copies a consistent snapshot page by page (WAL readers never
block the writers), then the copy is checked with ``PRAGMA integrity_check``. PostgreSQL:
``pg_dump`` in its custom format (a consistent snapshot of one transaction), restored with
``pg_restore --clean``. Media files are not in the database: back up the media folder with
any file tool (names are content hashes, so an incremental copy is exact).
"""

from __future__ import annotations

import shutil
import sqlite3
import subprocess
from pathlib import Path
from urllib.parse import parse_qs, unquote, urlsplit

from sqlalchemy.engine import make_url


class BackupError(RuntimeError):
    """A backup or restore that could not be made; the message says why."""


def sqlite_path(url: str) -> Path | None:
    """Return the file of an SQLite URL, or None for another database."""
    parsed = make_url(url)
    if parsed.get_backend_name() != "sqlite":
        return None
    if not parsed.database or parsed.database == ":memory:":
        raise BackupError("an in-memory SQLite database cannot be backed up")
    return Path(parsed.database)


def libpq_url(url: str) -> tuple[str, str | None]:
    """Return a libpq URL for pg_dump and the schema its search_path names (if any)."""
    parsed = make_url(url).set(drivername="postgresql")
    schema = None
    options = parse_qs(urlsplit(url).query).get("options", [])
    for option in options:
        text = unquote(option)
        if "search_path=" in text:
            schema = text.split("search_path=", 1)[1].split(",")[0].split()[0]
    return parsed.render_as_string(hide_password=False), schema


def backup(url: str, out: Path) -> str:
    """Write a backup of the database at ``url`` to ``out``; return a one-line summary."""
    out.parent.mkdir(parents=True, exist_ok=True)
    path = sqlite_path(url)
    if path is not None:
        return _backup_sqlite(path, out)
    return _backup_postgresql(url, out)


def _backup_sqlite(path: Path, out: Path) -> str:
    if not path.exists():
        raise BackupError(f"no database file at {path}")
    partial = out.with_name(out.name + ".partial")
    partial.unlink(missing_ok=True)
    source = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=30)
    target = sqlite3.connect(partial)
    try:
        # Pages in steps, so writers are held up for a step at most, never for the whole copy.
        source.backup(target, pages=256, sleep=0.005)
        check = target.execute("PRAGMA integrity_check").fetchone()[0]
        target.execute("PRAGMA journal_mode=DELETE")  # one self-contained file
    finally:
        target.close()
        source.close()
    if check != "ok":
        partial.unlink(missing_ok=True)
        raise BackupError(f"the copy failed its integrity check: {check}")
    partial.replace(out)
    return f"SQLite backup of {path} written to {out} ({out.stat().st_size} bytes, integrity ok)"


def _tool(name: str) -> str:
    found = shutil.which(name)
    if not found:
        raise BackupError(f"{name} is not installed (Debian: apt-get install postgresql-client)")
    return found


def _backup_postgresql(url: str, out: Path) -> str:
    dsn, schema = libpq_url(url)
    command = [_tool("pg_dump"), "--format=custom", "--no-owner", "--file", str(out)]
    if schema:
        command += ["--schema", schema]
    result = subprocess.run([*command, "--dbname", dsn], capture_output=True, text=True)
    if result.returncode != 0:
        raise BackupError(f"pg_dump failed: {result.stderr.strip()}")
    return f"PostgreSQL backup written to {out} ({out.stat().st_size} bytes, pg_dump custom format)"


def restore(url: str, source: Path) -> str:
    """Replace the database at ``url`` with the backup in ``source``; stop the server first."""
    if not source.is_file():
        raise BackupError(f"no backup file at {source}")
    path = sqlite_path(url)
    if path is not None:
        return _restore_sqlite(source, path)
    dsn, _schema = libpq_url(url)
    result = subprocess.run(
        [_tool("pg_restore"), "--clean", "--if-exists", "--no-owner", "--dbname", dsn, str(source)],
        capture_output=True,
        text=True,
    )
    if result.returncode != 0:
        raise BackupError(f"pg_restore failed: {result.stderr.strip()}")
    return f"PostgreSQL database restored from {source}"


def _restore_sqlite(source: Path, path: Path) -> str:
    backup_db = sqlite3.connect(f"file:{source}?mode=ro", uri=True)
    try:
        check = backup_db.execute("PRAGMA integrity_check").fetchone()[0]
        if check != "ok":
            raise BackupError(f"{source} failed its integrity check: {check}")
        path.parent.mkdir(parents=True, exist_ok=True)
        target = sqlite3.connect(path, timeout=30)
        try:
            backup_db.backup(target)
        finally:
            target.close()
    except sqlite3.DatabaseError as exc:
        raise BackupError(f"{source} is not an SQLite backup: {exc}") from None
    finally:
        backup_db.close()
    return f"SQLite database {path} restored from {source}"
