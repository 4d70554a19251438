"""Parsed definitions of stored experiments, cached by the hash of their text."""

from __future__ import annotations

import hashlib
from functools import lru_cache

from app.models import Experiment
from avlab_core.definition import Definition, load_definition


@lru_cache(maxsize=64)
def _parse(sha256: str, text: str) -> Definition:
    return load_definition(text)


def definition_of(experiment: Experiment) -> Definition:
    """Return the experiment's parsed definition (parsed once per text per process)."""
    return _parse(experiment.definition_sha256, experiment.definition_yaml)


def text_sha256(text: str) -> str:
    """Return the SHA-256 of a definition text."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
