"""Experimenter login: CSRF, a fresh session at login, only one's own experiments."""

from __future__ import annotations

import re

from app.extensions import db
from app.services.accounts import create_user


def _csrf(html: str) -> str:
    return re.search(r'name="csrf_token" value="([^"]+)"', html).group(1)


def test_login_shows_only_own_experiments(client, tutor):
    create_user(db.session, "other", "other password")
    assert client.get("/console/").status_code == 302  # to the login page
    page = client.get("/console/login").get_data(as_text=True)
    assert (
        client.post(
            "/console/login", data={"username": "experimenter", "password": "correct horse battery"}
        ).status_code
        == 403
    )  # no CSRF token
    wrong = client.post(
        "/console/login",
        data={"csrf_token": _csrf(page), "username": "experimenter", "password": "x"},
    )
    assert "Wrong user name or password" in wrong.get_data(as_text=True)
    page = client.get("/console/login").get_data(as_text=True)
    ok = client.post(
        "/console/login",
        data={
            "csrf_token": _csrf(page),
            "username": "experimenter",
            "password": "correct horse battery",
        },
    )
    assert ok.status_code == 303
    assert "tutor" in client.get("/console/").get_data(as_text=True)


def test_another_experimenter_does_not_see_the_study(client, tutor):
    create_user(db.session, "other", "other password")
    page = client.get("/console/login").get_data(as_text=True)
    client.post(
        "/console/login",
        data={"csrf_token": _csrf(page), "username": "other", "password": "other password"},
    )
    listing = client.get("/console/").get_data(as_text=True)
    assert "Känslor hos en talande lärare" not in listing and "No studies yet" in listing
