"""The study builder's pages and JSON endpoints (issue 18), on SQLite and PostgreSQL: a login
and the page's CSRF token are needed; YAML -> form and form -> YAML; YAML that is not YAML
answers in plain words; saving goes through the YAML editor's service (validation, versions,
the audit log) and a refused text leaves the study as it was."""

from __future__ import annotations

import html
import json
import re

import pytest
import sqlalchemy as sa

from app.extensions import db
from app.models import AuditEntry, Experiment
from app.services.templates import templates
from tests.conftest import TUTOR_DEFINITION
from tests.console_support import Console, owner_console


@pytest.fixture
def anna(app, owner):
    """The instance's first account (administrator), logged in to the console."""
    return owner_console(app, owner)


def call(console: Console, path: str, body: object, *, token: bool = True):
    """POST JSON as the builder's script does (the page's CSRF token in X-CSRFToken)."""
    headers = {"Accept": "application/json"}
    if token:
        headers["X-CSRFToken"] = console.token()
    return console.client.post(
        f"/console/builder/{path}",
        data=json.dumps(body),
        headers=headers,
        content_type="application/json",
    )


def _editor_text(page: str) -> str:
    match = re.search(r'<textarea id="definition"[^>]*>(.*?)</textarea>', page, re.DOTALL)
    assert match, "no editor in the page"
    return html.unescape(match.group(1))


def test_the_endpoints_need_a_login_and_the_pages_token(app, anna):
    nobody = Console(app.test_client())
    refused = call(nobody, "form", {"yaml": "slug: a"})  # with the login page's token
    assert refused.status_code == 302 and "/console/login" in refused.headers["Location"]
    without = call(anna, "form", {"yaml": "slug: a"}, token=False)
    assert without.status_code == 403 and without.get_json()["error"] == "csrf_failed"


def test_yaml_becomes_the_form_and_the_form_the_same_definition(anna):
    text = TUTOR_DEFINITION.read_text(encoding="utf-8")
    reply = call(anna, "form", {"yaml": text})
    assert reply.status_code == 200
    body = reply.get_json()
    assert [b["fields"]["id"] for b in body["form"]["blocks"]] == [
        "hearing",
        "identification",
        "preference",
        "exit",
    ]
    assert body["issues"] == []
    judged = next(f for f in body["files"] if f["clip"] == "tutor_{situation}_{audio}_{visual}")
    assert len(judged["files"]) == 96 and not judged["made"]

    # A field changed in the form: the YAML written says it, and loads as the tutor study.
    form = body["form"]
    form["study"]["fields"]["title"] = "Emotions of a tutor"
    written = call(anna, "yaml", {"form": form}).get_json()
    assert "title: Emotions of a tutor\n" in written["yaml"] and written["issues"] == []
    again = call(anna, "form", {"yaml": written["yaml"]}).get_json()
    assert again["form"] == form  # and back: the form it was


def test_not_yaml_is_said_in_plain_words_and_problems_are_listed(anna):
    bad = call(anna, "form", {"yaml": "slug: a\ntitle: [unclosed\n"})
    assert bad.status_code == 422
    issue = bad.get_json()["issues"][0]
    assert issue["line"] == 2 and "is not closed" in issue["message"]

    # YAML that is a definition with problems still fills the form; the problems are listed.
    partial = call(anna, "form", {"yaml": "slug: a\ntitle: T\nconsent: C\n"}).get_json()
    assert partial["form"]["study"]["fields"]["slug"] == "a"
    assert [i["path"] for i in partial["issues"]] == ["blocks"]


def test_a_form_not_shaped_as_the_builder_makes_it_is_refused(anna):
    reply = call(anna, "yaml", {"form": {"study": {}, "blocks": "x"}})
    assert reply.status_code == 400
    assert reply.get_json() == {
        "error": "invalid_form",
        "message": "the form is not the builder's: blocks must be a list",
    }
    assert call(anna, "yaml", {"nothing": 1}).get_json()["error"] == "bad_request"


def test_the_builder_creates_a_study_through_the_editors_service(anna):
    page = anna.get("/console/new/builder?template=mos")
    assert page.status_code == 200
    text = _editor_text(page.get_data(as_text=True))
    assert 'id="builder-layout"' in page.get_data(as_text=True)
    assert "slug: mos" in text
    # An unknown template is answered by the chooser, naming it.
    unknown = anna.get("/console/new/builder?template=nope")
    assert unknown.status_code == 303 and unknown.headers["Location"].endswith("template=nope")

    refused = anna.post(
        "/console/new/builder", {"definition": text.replace("kind: rating", "kind: ratin", 1)}
    )
    assert refused.status_code == 422 and 'id="issues"' in refused.get_data(as_text=True)
    assert db.session.scalar(sa.select(sa.func.count()).select_from(Experiment)) == 0

    created = anna.post("/console/new/builder", {"definition": text})
    assert created.status_code == 303 and created.headers["Location"].endswith(
        "/console/s/mos/media"
    )
    actions = db.session.scalars(sa.select(AuditEntry.action)).all()
    assert "study.create" in actions


def test_edit_in_builder_saves_as_the_definition_page_does(anna, tutor):
    definition = anna.get("/console/s/tutor/definition").get_data(as_text=True)
    assert 'href="/console/s/tutor/builder"' in definition
    page = anna.get("/console/s/tutor/builder").get_data(as_text=True)
    text = _editor_text(page)
    assert text == tutor.definition_yaml

    before = tutor.definition_yaml
    bad = anna.post(
        "/console/s/tutor/builder", {"definition": text.replace("slug: tutor", "slug: T!")}
    )
    assert bad.status_code == 422
    db.session.refresh(tutor)
    assert tutor.definition_yaml == before

    saved = anna.post(
        "/console/s/tutor/builder",
        {"definition": text.replace("title: Test 1", "title: Test one", 1)},
    )
    assert saved.status_code == 303
    db.session.refresh(tutor)
    assert "title: Test one" in tutor.definition_yaml
    assert (
        db.session.scalar(
            sa.select(sa.func.count())
            .select_from(AuditEntry)
            .where(AuditEntry.action == "study.edit")
        )
        == 1
    )


def test_every_template_opens_in_the_builder(anna):
    # The mapping of each template is checked in tests/unit/test_builder_form.py; here, that
    # each one's page is the builder holding its text.
    for tpl in templates():
        page = anna.get(f"/console/new/builder?template={tpl.name}").get_data(as_text=True)
        assert 'id="builder-layout"' in page, tpl.name
        assert _editor_text(page) == tpl.text, tpl.name
