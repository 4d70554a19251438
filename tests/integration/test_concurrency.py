"""Against `avlab serve` on each backend: concurrent retries and racing tabs store one answer."""

from __future__ import annotations

import json
import threading
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import sqlalchemy as sa

from tests.e2e.conftest import LiveServer, serve_study


@pytest.fixture
def server(
    database_template: dict[str, Any], tmp_path: Path, tutor_dir: Path
) -> Iterator[LiveServer]:
    yield from serve_study(database_template, tmp_path, tutor_dir / "experiment.yaml", 1)


def _start(server: LiveServer) -> str:
    """Consent and start the participant directly through the services."""
    from app.extensions import db
    from app.services import participants as svc

    app = server.app()
    with app.app_context():
        participant = svc.by_token(db.session, server.tokens[0])
        svc.give_consent(db.session, participant)
        svc.start(db.session, participant, {"age": "30", "gender": "male", "native_language": "sv"})
        db.session.remove()
        db.engine.dispose()
    return server.tokens[0]


def _post(server: LiveServer, token: str, body: dict[str, Any]) -> tuple[int, dict[str, Any]]:
    request = urllib.request.Request(
        f"{server.url}/api/answers",
        data=json.dumps(body).encode(),
        method="POST",
        headers={"Content-Type": "application/json", "X-Avlab-Token": token},
    )
    try:
        with urllib.request.urlopen(request, timeout=10) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read())


def _race(
    server: LiveServer, token: str, bodies: list[dict[str, Any]]
) -> list[tuple[int, dict[str, Any]]]:
    results: list[tuple[int, dict[str, Any]]] = [None] * len(bodies)  # type: ignore[list-item]
    barrier = threading.Barrier(len(bodies))

    def send(i: int) -> None:
        barrier.wait()
        results[i] = _post(server, token, bodies[i])

    threads = [threading.Thread(target=send, args=(i,)) for i in range(len(bodies))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return results


def _stored(server: LiveServer) -> list[str]:
    from app.extensions import db
    from app.models import Answer

    app = server.app()
    with app.app_context():
        keys = db.session.scalars(sa.select(Answer.idempotency_key)).all()
        db.session.remove()
        db.engine.dispose()
    return list(keys)


def test_the_same_answer_sent_six_times_at_once_is_stored_once(server: LiveServer):
    token = _start(server)
    body = {
        "idempotency_key": "retry-storm-0001",
        "seq": 0,
        "response": "angry",
        "rt_ms": 500,
        "replays": 0,
    }
    results = _race(server, token, [body] * 6)
    assert all(status in (200, 201) for status, _ in results), results
    assert len({reply["answer_id"] for _, reply in results}) == 1
    assert sorted(status for status, _ in results).count(201) == 1
    assert _stored(server) == ["retry-storm-0001"]


def test_two_tabs_racing_on_one_trial_store_one_answer(server: LiveServer):
    token = _start(server)
    bodies = [
        {"idempotency_key": f"tab-{i}-racing-key", "seq": 0, "response": "happy", "rt_ms": 400}
        for i in range(4)
    ]
    results = _race(server, token, bodies)
    statuses = sorted(status for status, _ in results)
    assert statuses == [201, 409, 409, 409], results
    assert {r["error"] for s, r in results if s == 409} == {"already_answered"}
    assert len(_stored(server)) == 1
