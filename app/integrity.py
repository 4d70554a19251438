"""The answer hash chain: each answer's hash covers its content and the previous answer's hash.

Pure (no Flask, no SQL). ``link`` is computed when an answer is stored; ``verify_chain``
recomputes a participant's chain from the stored rows, so that an edited row, a deleted row
(a gap in the sequence numbers, or a chain that no longer links) and a deleted last answer
(the participant's stored head no longer matches) are all reported. The encoding below is a
stored contract: changing it would make every existing chain fail to verify.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any

GENESIS = "0" * 64  # the "previous hash" of a participant's first answer

# The answer's fields the chain covers, in the order they are encoded.
CHAINED_FIELDS = (
    "seq",
    "block",
    "trial",
    "idempotency_key",
    "response",
    "rt_ms",
    "replays",
    "timed_out",
    "presented_at",
    "answered_at",
    "received_at",
    "onset_lag_ms",
    "played_to_end",
    "stalls",
    "autoplay_blocked",
    "media_error",
    "playback",
)


def _plain(value: Any) -> Any:
    if isinstance(value, datetime):
        aware = value if value.tzinfo else value.replace(tzinfo=UTC)
        return aware.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")
    if isinstance(value, float) and value.is_integer():
        return int(value)  # 500 and 500.0 read back alike from every backend
    return value


def encode(row: Mapping[str, Any]) -> bytes:
    """Return the canonical bytes of an answer's chained fields."""
    plain = {name: _plain(row.get(name)) for name in CHAINED_FIELDS}
    return json.dumps(plain, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode()


def link(previous: str | None, row: Mapping[str, Any]) -> str:
    """Return the chain hash of an answer that follows ``previous`` (None for the first)."""
    digest = hashlib.sha256((previous or GENESIS).encode("ascii"))
    digest.update(encode(row))
    return digest.hexdigest()


@dataclass(frozen=True)
class ChainProblem:
    """One thing wrong in a participant's chain."""

    seq: int | None
    problem: str


def verify_chain(
    rows: Sequence[Mapping[str, Any]], *, head: str | None, answered: int
) -> list[ChainProblem]:
    """Check a participant's answers (in seq order) against their chain and stored head.

    :param rows: the answers with the ``CHAINED_FIELDS`` and their stored ``chain``.
    :param head: the chain hash the participant row holds (that of the last answer).
    :param answered: how many answers the participant row says were stored.
    """
    problems: list[ChainProblem] = []
    previous: str | None = None
    expected_seq = 0
    for row in rows:
        seq = row["seq"]
        if seq != expected_seq:
            problems.append(ChainProblem(seq, f"answer(s) before seq {seq} are missing"))
        expected_seq = seq + 1
        # Linking to the previous row's *stored* hash pins a problem on the row it is in: an
        # edited row fails alone, a deleted one fails the row after it (with a seq gap).
        if row.get("chain") != link(previous, row):
            problems.append(ChainProblem(seq, "edited, or the answer before it was deleted"))
        previous = row.get("chain")
    if len(rows) != answered:
        problems.append(
            ChainProblem(None, f"{answered} answers were stored, {len(rows)} are there")
        )
    if (previous if rows else None) != head:
        problems.append(ChainProblem(None, "the last answer was edited or deleted"))
    return problems
