"""The study builder: a form beside the YAML it writes (``avlab_core.definition.builder_form``).

Two pages (a new study, and *Edit in builder* for a study) that save through the same service
as the YAML editor, and two JSON endpoints the page's script calls as either side changes:
``builder/form`` (YAML -> form) and ``builder/yaml`` (form -> YAML). Both need a console login
and the page's CSRF token; neither stores anything.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from flask import redirect, request, url_for
from flask_login import login_required
from werkzeug.wrappers import Response

from app.experimenter import bp
from app.experimenter.common import page, study
from app.experimenter.studies import create_posted, save_posted, template_text
from app.extensions import db
from app.refusals import BadRequest
from app.services import studies
from app.services import templates as study_templates
from avlab_core.definition import DefinitionError, Issue, load_definition
from avlab_core.definition import builder_form as bf

# A definition the builder is sent is at most what the editor takes.
MAX_BUILDER_CHARS = 2 * 1024 * 1024
# A new study in the builder starts from this (every field the form has is then empty).
BLANK = "slug: my-study\ntitle: My study\nlanguage: en\nconsent: |\n  What the study is.\n"


def _issues(text: str) -> list[Issue]:
    """Return the problems the definition loader finds in a text (none when it loads)."""
    try:
        load_definition(text)
    except DefinitionError as exc:
        return list(exc.issues)
    return []


def _issue_docs(issues: list[Issue]) -> list[dict[str, Any]]:
    return [{"path": i.path, "line": i.line, "message": i.message} for i in issues]


def _body(name: str) -> Any:
    body = request.get_json(silent=True)
    if not isinstance(body, dict) or name not in body:
        raise BadRequest("bad_request", f"the body must be a JSON object with {name!r}")
    return body[name]


@bp.post("/builder/form")
@login_required
def builder_form() -> tuple[dict[str, Any], int]:
    """YAML -> the form: ``{form, files, issues}``; a text that is not YAML (or not a
    mapping) answers 422 with the problem in plain words, and the page keeps its form."""
    text = _body("yaml")
    if not isinstance(text, str) or len(text) > MAX_BUILDER_CHARS:
        raise BadRequest("bad_request", "yaml must be text of at most 2 MB")
    try:
        data = bf.load_data(text)
    except DefinitionError as exc:
        return {"error": "not_yaml", "issues": _issue_docs(exc.issues)}, 422
    return {
        "form": bf.to_form(data),
        "files": [asdict(f) for f in bf.pattern_files(data)],
        "issues": _issue_docs(_issues(text)),
    }, 200


@bp.post("/builder/yaml")
@login_required
def builder_yaml() -> tuple[dict[str, Any], int]:
    """The form -> YAML: ``{yaml, files, issues}`` (the issues of the YAML written)."""
    try:
        built, issues = bf.build(_body("form"), _issues)
    except bf.BadForm as exc:
        raise BadRequest("invalid_form", f"the form is not the builder's: {exc}") from None
    return {
        "yaml": built.yaml,
        "files": [asdict(f) for f in built.files],
        "issues": _issue_docs(issues),
    }, 200


def _builder_page(text: str, error: DefinitionError | None, **context: Any) -> tuple[str, int]:
    return page(
        "builder.html",
        text=text,
        error=error,
        layout=bf.layout(),
        status=422 if error else 200,
        **context,
    )


@bp.route("/new/builder", methods=["GET", "POST"])
@login_required
def new_builder() -> tuple[str, int] | Response:
    """Build a new study in the form (``?template=NAME`` opens a shipped template in it);
    creating it goes through the service the YAML editor uses."""
    text, error = BLANK, None
    chosen = request.args.get("template") if request.method == "GET" else None
    if chosen:
        try:
            text = template_text(chosen)
        except study_templates.UnknownTemplate:
            # The chooser answers an unknown name (404, naming it, beside those there are).
            return redirect(url_for("experimenter.new_study", template=chosen), code=303)
    if request.method == "POST":
        text, outcome = create_posted(text)
        if isinstance(outcome, Response):
            return outcome
        error = outcome
    return _builder_page(text, error, action=url_for("experimenter.new_builder"), chosen=chosen)


@bp.route("/s/<slug>/builder", methods=["GET", "POST"])
@login_required
def study_builder(slug: str) -> tuple[str, int] | Response:
    """Edit a study's definition in the builder; saving is the definition page's saving
    (validation, a new version once people have started, the audit log)."""
    posting = request.method == "POST"
    experiment = study(slug, "editor", writable=True)
    text, error = experiment.definition_yaml, None
    if posting:
        text, outcome = save_posted(experiment, text, "experimenter.study_builder")
        if isinstance(outcome, Response):
            return outcome
        error = outcome
    return _builder_page(
        text,
        error,
        action=url_for("experimenter.study_builder", slug=slug),
        started=studies.started_count(db.session, experiment),
    )
