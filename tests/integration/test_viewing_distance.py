"""The viewing-distance estimate on the server (``POST /api/viewing_distance``): computed
from the browser's measures, stored per session, given back in the runner's document and
exported in participants.csv; bad measures refused with nothing stored."""

from __future__ import annotations

import csv
import math
from typing import Any

import pytest
import sqlalchemy as sa

from app.export import write_export
from app.extensions import db
from app.models import ClientEvent, Participant
from tests.conftest import redefine

SWEEP_AT_50_CM = 500 * math.tan(math.radians(13.5)) * 4.0  # px at 4 px per mm


@pytest.fixture
def measured(app: Any, tutor: Any) -> Any:
    """The tutor study asking for the blind spot, three sweeps."""
    return redefine(
        app,
        tutor,
        "requirements:\n",
        "requirements:\n  viewing_distance: {method: blind_spot, repetitions: 3}\n",
    )


def _post(client: Any, token: str, body: Any) -> Any:
    return client.post("/api/viewing_distance", json=body, headers={"X-Avlab-Token": token})


def _stored(token: str) -> tuple[float | None, float | None, int]:
    db.session.expire_all()
    p = db.session.scalar(sa.select(Participant).where(Participant.token == token))
    events = db.session.scalar(
        sa.select(sa.func.count())
        .select_from(ClientEvent)
        .where(ClientEvent.participant_id == p.id, ClientEvent.kind == "viewing_distance")
    )
    return p.px_per_mm, p.viewing_distance_cm, events


def _participants_csv(experiment: Any, out: Any) -> list[dict[str, str]]:
    write_export(db.session, experiment, out)
    with (out / "participants.csv").open(encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def test_the_estimate_is_computed_stored_given_back_and_exported(
    measured, participants, client, tmp_path
):
    token = participants.started(measured)
    doc = participants.session(token)
    assert doc["requirements"]["viewing_distance"] == {
        "method": "blind_spot",
        "repetitions": 3,
        "video_width_deg": None,
    }
    assert doc["viewing"] is None
    sweeps = [SWEEP_AT_50_CM * 0.8, SWEEP_AT_50_CM, SWEEP_AT_50_CM * 1.2]  # 40, 50, 60 cm
    response = _post(client, token, {"card_width_px": 342.4, "blind_spot_px": sweeps})
    assert response.status_code == 201, response.get_json()
    body = response.get_json()
    assert body["px_per_mm"] == pytest.approx(4.0)
    assert body["viewing_distance_cm"] == pytest.approx(50.0)
    px_mm, cm, events = _stored(token)
    assert (round(px_mm, 6), round(cm, 6), events) == (4.0, 50.0, 1)
    # A reload does not measure again: the runner's document has the estimate.
    assert participants.session(token)["viewing"]["viewing_distance_cm"] == pytest.approx(50.0)
    (row,) = _participants_csv(measured, tmp_path / "out")
    assert (row["px_per_mm"], row["viewing_distance_cm"]) == ("4", "50")
    assert list(row)[-3:] == ["px_per_mm", "viewing_distance_cm", "abandoned"]
    with (tmp_path / "out" / "events.csv").open(encoding="utf-8", newline="") as f:
        (event,) = [e for e in csv.DictReader(f) if e["kind"] == "viewing_distance"]
    assert (
        '"card_width_px": 342.4' in event["detail"] and '"method": "blind_spot"' in event["detail"]
    )


def test_the_card_alone_stores_the_screens_scale_and_no_distance(
    app, tutor, participants, client, tmp_path
):
    card = redefine(
        app, tutor, "requirements:\n", "requirements:\n  viewing_distance: {method: card}\n"
    )
    token = participants.started(card)
    # Sweeps sent anyway are no part of the card's measure.
    response = _post(client, token, {"card_width_px": 300.0, "blind_spot_px": [1, 2]})
    assert response.status_code == 201, response.get_json()
    assert response.get_json()["viewing_distance_cm"] is None
    px_mm, cm, events = _stored(token)
    assert (round(px_mm, 4), cm, events) == (3.5047, None, 1)
    (row,) = _participants_csv(card, tmp_path / "out")
    assert (row["px_per_mm"], row["viewing_distance_cm"]) == ("3.505", "")


@pytest.mark.parametrize(
    ("body", "fragment"),
    [
        ({"card_width_px": 30, "blind_spot_px": [400] * 3}, "outside 1 to 20"),
        ({"card_width_px": 342.4}, "blind_spot_px must be a list of 3 distances"),
        ({"card_width_px": 342.4, "blind_spot_px": [400, "x", 400]}, "blind_spot_px[1]"),
        ([342.4], "the body must be a JSON object"),
    ],
)
def test_bad_measures_are_refused_and_nothing_stored(
    measured, participants, client, body, fragment
):
    token = participants.started(measured)
    response = _post(client, token, body)
    assert response.status_code == 422
    assert response.get_json()["error"] == "invalid_measure"
    assert fragment in response.get_json()["message"]
    assert _stored(token) == (None, None, 0)


def test_a_study_without_it_refuses_a_measure_and_exports_no_columns(
    tutor, participants, client, tmp_path
):
    token = participants.started(tutor)
    response = _post(client, token, {"card_width_px": 342.4})
    assert response.status_code == 422
    assert response.get_json()["message"] == "this study asks for no viewing distance"
    assert _stored(token) == (None, None, 0)
    (row,) = _participants_csv(tutor, tmp_path / "out")
    assert "px_per_mm" not in row and "viewing_distance_cm" not in row


def test_a_browser_cannot_post_the_servers_event(measured, participants, client):
    token = participants.started(measured)
    forged = client.post(
        "/api/events",
        json={"kind": "viewing_distance", "detail": {"px_per_mm": 9}},
        headers={"X-Avlab-Token": token},
    )
    assert forged.status_code == 422 and forged.get_json()["error"] == "invalid_event"
