"""The console's access matrix: every route, as nobody, the owner, an editor, a viewer,
another experimenter and the administrator; and CSRF refused on every state-changing route.

Anonymous visitors are sent to the login page; an account with no role on the study gets
404 and nothing of the study; a role too low gets 403; CSRF-less posts get 403 and change
nothing. Every route of the blueprint must be listed here (a new route fails the test).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import sqlalchemy as sa

from app.extensions import db
from app.models import AuditEntry, Participant, RecruitmentLink
from tests.console_support import ROLES, console_for, make_team

ORDER = ("viewer", "editor", "owner", "admin")
TITLE = "Känslor hos en talande lärare"


@dataclass(frozen=True)
class Route:
    """A console route: how to call it, who may, whether a call uses something up."""

    endpoint: str
    method: str
    url: str
    need: str  # "any" (every account), viewer, editor, owner, admin
    data: dict[str, Any] = field(default_factory=dict)
    once: bool = False  # the first allowed call changes what later calls find

    @property
    def id(self) -> str:
        return f"{self.method} {self.endpoint}"


S = "/console/s/tutor"
ROUTES = [
    Route("index", "GET", "/console/", "any"),
    Route("new_study", "GET", "/console/new", "any"),
    Route("new_study", "POST", "/console/new", "any", {"definition": "slug: [unclosed"}),
    Route("new_builder", "GET", "/console/new/builder", "any"),
    Route("new_builder", "POST", "/console/new/builder", "any", {"definition": "slug: [unclosed"}),
    Route("builder_form", "POST", "/console/builder/form", "any"),  # JSON: a form is a 400
    Route("builder_yaml", "POST", "/console/builder/yaml", "any"),
    Route("study", "GET", f"{S}/", "viewer"),
    Route("definition", "GET", f"{S}/definition", "viewer"),
    Route("definition", "POST", f"{S}/definition", "editor", {"definition": "{TEXT}"}),
    Route("study_builder", "GET", f"{S}/builder", "editor"),
    Route("study_builder", "POST", f"{S}/builder", "editor", {"definition": "{TEXT}"}),
    Route("definition_version", "GET", f"{S}/definition/v1", "viewer"),
    Route("definition_diff", "GET", f"{S}/definition/diff?from=1&to=1", "viewer"),
    Route("media", "GET", f"{S}/media", "viewer"),
    Route("upload", "POST", f"{S}/media", "editor"),
    Route("delete_media", "POST", f"{S}/media/delete", "editor", {"name": "nothing.wav"}),
    Route("head_clip", "POST", f"{S}/media/head", "editor", {"clip": "", "text": "hej"}),
    Route("pilot", "GET", f"{S}/pilot", "viewer"),
    Route("pilot_start", "POST", f"{S}/pilot/start", "editor"),
    Route(
        "preview", "POST", f"{S}/pilot/preview", "editor", {"block": "{BLOCK}", "trial": "{TRIAL}"}
    ),
    Route("pilot_wipe", "POST", f"{S}/pilot/wipe", "editor"),
    Route("recruitment", "GET", f"{S}/recruitment", "viewer"),
    Route("recruitment_state", "POST", f"{S}/recruitment/state", "editor", {"open": "1"}),
    Route("personal_links", "POST", f"{S}/links/personal", "editor", {"n": "2"}),
    Route("unused_links", "GET", f"{S}/links/unused.csv", "editor"),
    Route("open_link", "POST", f"{S}/links/open", "editor", {"quota": "5"}),
    Route("revoke_link", "POST", f"{S}/links/{{LINK}}/revoke", "editor"),
    Route(
        "revoke_personal",
        "POST",
        f"{S}/links/personal/revoke",
        "editor",
        {"participant": "{STARTED}"},
    ),
    Route(
        "recruitment_settings",
        "POST",
        f"{S}/recruitment/settings",
        "editor",
        {"prolific.completion_code": "C0DE"},
    ),
    Route("monitor", "GET", f"{S}/monitor", "viewer"),
    Route("monitor_json", "GET", f"{S}/monitor.json", "viewer"),
    Route("analysis_json", "GET", f"{S}/analysis.json", "viewer"),
    Route("report_start", "POST", f"{S}/report", "viewer"),
    Route("report_file", "GET", f"{S}/report/", "viewer"),
    Route("data", "GET", f"{S}/data", "viewer"),
    Route("incomplete_runs", "POST", f"{S}/data/incomplete", "editor", {"setting": "keep"}),
    Route("export_zip", "GET", f"{S}/export.zip", "viewer"),
    Route("report_zip", "GET", f"{S}/report.zip", "viewer"),
    Route("archive_json", "GET", f"{S}/archive.json", "viewer"),
    Route(
        "delete_participant", "GET", f"{S}/participants/delete?participant={{STARTED}}", "editor"
    ),
    Route(
        "delete_participant",
        "POST",
        f"{S}/participants/delete",
        "editor",
        {"participant": "{STARTED}"},
    ),
    Route("archive", "POST", f"{S}/archive", "owner", {"archived": "0"}),
    Route("delete_study", "GET", f"{S}/delete", "owner"),
    Route("delete_study", "POST", f"{S}/delete", "owner", {"confirm": "not the slug"}),
    Route("team", "GET", f"{S}/team", "viewer"),
    Route("share", "POST", f"{S}/team", "owner", {"username": "spare", "role": "viewer"}),
    Route("log", "GET", f"{S}/log", "viewer"),
    Route("audit_page", "GET", "/console/audit", "any"),
    Route("audit_csv", "GET", "/console/audit.csv", "any"),
    Route("accounts", "GET", "/console/accounts", "admin"),
    Route(
        "create_account",
        "POST",
        "/console/accounts",
        "admin",
        {"username": "{NEW}", "password": "another password"},
    ),
    Route(
        "disable_account", "POST", "/console/accounts/{SPARE}/disabled", "admin", {"disabled": "1"}
    ),
    Route(
        "reset_password",
        "POST",
        "/console/accounts/{SPARE}/password",
        "admin",
        {"password": "new long password"},
    ),
]
ROUTES.append(  # last: it takes the editor's role away
    Route("unshare", "POST", f"{S}/team/remove", "owner", {"username": "edith"}, once=True)
)
NOT_CONSOLE_ACTIONS = {"login", "logout"}  # the login views belong to the login security


def test_every_console_route_is_in_the_matrix(app):
    listed = {(f"experimenter.{r.endpoint}", r.method) for r in ROUTES}
    routes = {
        (rule.endpoint, method)
        for rule in app.url_map.iter_rules()
        if rule.endpoint.startswith("experimenter.")
        and rule.endpoint.split(".")[1] not in NOT_CONSOLE_ACTIONS
        for method in rule.methods - {"HEAD", "OPTIONS"}
    }
    assert routes == listed


@pytest.fixture
def world(app, tutor, participants):
    """The tutor study with a team, a started participant, an open link and a report."""
    from app.services.monitor import answers_fingerprint
    from avlab_core.definition import load_definition

    team = make_team(app, tutor)
    started = participants.started(tutor)
    link = RecruitmentLink(experiment_id=tutor.id, token="t" * 40)
    db.session.add(link)
    db.session.commit()
    definition = load_definition(tutor.definition_yaml)
    block = definition.spec.blocks[0].id
    # A finished report at the current answers, so that report routes have one to serve and
    # starting one finds it current (no analysis runs in the access test).
    reports = Path(app.config["MEDIA_FOLDER"]).parent / "reports"
    folder = reports / "tutor" / answers_fingerprint(db.session, tutor)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "report.html").write_text("<h1>report</h1>")
    public_id = db.session.scalar(
        sa.select(Participant.public_id).where(Participant.token == started)
    )
    return {
        **team,
        "values": {
            "{TEXT}": tutor.definition_yaml,
            "{BLOCK}": block,
            "{TRIAL}": definition.trials[block][0].id,
            "{LINK}": str(link.id),
            "{STARTED}": public_id,
            "{SPARE}": str(team["users"]["spare"].id),
        },
    }


def _fill(text: str, values: dict[str, str], n: int) -> str:
    for key, value in {**values, "{NEW}": f"newuser{n}"}.items():
        text = text.replace(key, value)
    return text


def _call(console, route: Route, world, n: int, *, with_token: bool = True):
    url = _fill(route.url, world["values"], n)
    if route.method == "GET":
        return console.get(url)
    data = {k: _fill(v, world["values"], n) for k, v in route.data.items()}
    if not with_token:
        return console.client.post(url, data=data)
    return console.post(url, data)


def _allowed(role: str, need: str) -> bool:
    if role == "anonymous":
        return False
    if need == "any":
        return True
    if need == "admin":
        return role == "admin"
    return role in ORDER and ORDER.index(role) >= ORDER.index(need)


def test_access(app, world):
    # One study for all routes, in order: every call leaves it usable for the next (the one
    # route that takes something away, unshare, comes last). Within a route, denied roles
    # first, then the allowed ones from the lowest up. Each role logs in once (a login is a
    # password hash) and keeps its session across the routes, as a person in a browser does.
    consoles = {role: console_for(app, role, world) for role in ROLES}
    for route in ROUTES:
        check_route(consoles, world, route)


def check_route(consoles: dict[str, Any], world, route: Route) -> None:
    """Call one route as every role and check who gets in."""
    roles = sorted(
        ROLES, key=lambda r: (_allowed(r, route.need), ORDER.index(r) if r in ORDER else -1)
    )
    allowed_calls = 0
    for n, role in enumerate(roles):
        reply = _call(consoles[role], route, world, n)
        body = reply.get_data().decode("utf-8", "replace")
        reply.close()
        where = (route.id, role, reply.status_code)
        if role == "anonymous":
            assert reply.status_code == 302, where
            assert "/console/login" in reply.headers["Location"], where
        elif _allowed(role, route.need):
            if route.once and allowed_calls:
                continue
            allowed_calls += 1
            assert reply.status_code not in (302, 401, 403, 404, 405, 500), (*where, body[:300])
        elif route.need == "admin" or role == "other":
            assert reply.status_code == 404, where
            # Nothing of the study: neither its title nor a participant (the slug asked for
            # may be echoed).
            assert TITLE not in body and world["values"]["{STARTED}"] not in body, where
        else:
            assert reply.status_code == 403, where
    assert allowed_calls >= 1, route.id


def test_csrf_refused_on_every_state_changing_route(app, world):
    consoles = {role: console_for(app, role, world) for role in ("owner", "admin")}
    for route in (r for r in ROUTES if r.method == "POST"):
        console = consoles["admin" if route.need == "admin" else "owner"]
        before = db.session.scalar(sa.select(sa.func.count()).select_from(AuditEntry))
        reply = _call(console, route, world, 0, with_token=False)
        assert reply.status_code == 403, route.id
        assert "csrf" in reply.get_data(as_text=True).lower(), route.id
        db.session.expire_all()
        after = db.session.scalar(sa.select(sa.func.count()).select_from(AuditEntry))
        assert after == before, route.id
