"""A stimulus set's manifest: every file's SHA-256 and the settings that made it.

Two runs with the same settings must give the same manifest (the stimuli are reproducible):
it has no timestamps and no absolute paths, and it names the versions of the tools whose
output it records (eSpeak NG's library, ffmpeg), since another version may give other bytes.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path
from typing import Any

MANIFEST_FORMAT = "avlab-stimulus-manifest"
MANIFEST_VERSION = 1
MANIFEST_NAME = "manifest.json"


def file_sha256(path: str | Path) -> str:
    """Return the hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as stream:
        for block in iter(lambda: stream.read(1 << 16), b""):
            digest.update(block)
    return digest.hexdigest()


def tool_versions() -> dict[str, str]:
    """Return the versions of the packages whose output ends up in the stimulus files."""
    versions = {}
    for package in ("espeakng-loader", "imageio-ffmpeg", "avlab"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return versions


def build_manifest(root: Path, files: Iterable[Path], settings: dict[str, Any]) -> dict[str, Any]:
    """Return the manifest object for ``files`` (paths relative to ``root``, sorted)."""
    entries = []
    for path in sorted({Path(p) for p in files}, key=lambda p: p.relative_to(root).as_posix()):
        entries.append(
            {
                "path": path.relative_to(root).as_posix(),
                "bytes": path.stat().st_size,
                "sha256": file_sha256(path),
            }
        )
    return {
        "format": MANIFEST_FORMAT,
        "version": MANIFEST_VERSION,
        "tools": tool_versions(),
        "settings": settings,
        "files": entries,
    }


def write_manifest(root: str | Path, files: Iterable[Path], settings: dict[str, Any]) -> Path:
    """Write ``manifest.json`` into ``root`` for ``files`` and return its path."""
    root = Path(root)
    manifest = build_manifest(root, files, settings)
    path = root / MANIFEST_NAME
    path.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    return path


def verify_manifest(root: str | Path) -> list[str]:
    """Return the problems found checking ``root``'s files against its manifest (empty = fine)."""
    root = Path(root)
    manifest = json.loads((root / MANIFEST_NAME).read_text(encoding="utf-8"))
    problems = []
    for entry in manifest["files"]:
        path = root / entry["path"]
        if not path.is_file():
            problems.append(f"{entry['path']}: missing")
        elif file_sha256(path) != entry["sha256"]:
            problems.append(f"{entry['path']}: SHA-256 differs from the manifest")
    return problems
