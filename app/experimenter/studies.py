"""Console pages of the studies themselves: the list, a new study, its overview, its
definition (edited in the browser), archiving and deletion."""

from __future__ import annotations

import sqlalchemy as sa
from flask import redirect, request, url_for
from flask_login import login_required
from werkzeug.wrappers import Response

from app.experimenter import bp
from app.experimenter.common import actor, ip, note, page, store, study
from app.extensions import db
from app.models import Experiment, Participant
from app.refusals import BadRequest, NotFound
from app.services import access, audit, studies
from app.services import templates as study_templates
from app.services.definitions import diff_lines
from app.services.uploads import missing_clips
from avlab_core.definition import DefinitionError, Issue

MAX_DEFINITION_BYTES = 2 * 1024 * 1024


def _status_counts(experiment_ids: list[int]) -> dict[int, dict[str, int]]:
    rows = db.session.execute(
        sa.select(Participant.experiment_id, Participant.status, sa.func.count())
        .where(Participant.experiment_id.in_(experiment_ids), Participant.pilot.is_(False))
        .group_by(Participant.experiment_id, Participant.status)
    ).all()
    out: dict[int, dict[str, int]] = {}
    for experiment_id, status, n in rows:
        out.setdefault(experiment_id, {})[status] = n
    return out


@bp.get("/")
@login_required
def index() -> tuple[str, int]:
    """List the studies the account may see (own, shared; all for the administrator)."""
    archived = request.args.get("archived") == "1"
    visible = access.visible_studies(db.session, actor(), archived=archived)
    return page(
        "studies.html",
        visible=visible,
        counts=_status_counts([v.experiment.id for v in visible]),
        archived=archived,
    )


def definition_text() -> str:
    """Return the definition a form sends: its uploaded file, else its text area."""
    upload = request.files.get("file")
    if upload is not None and upload.filename:
        data = upload.read(MAX_DEFINITION_BYTES + 1)
        if len(data) > MAX_DEFINITION_BYTES:
            raise DefinitionError([Issue("", None, "larger than 2 MB")], upload.filename)
        try:
            return data.decode("utf-8").replace("\r\n", "\n")
        except UnicodeDecodeError:
            raise DefinitionError([Issue("", None, "not UTF-8 text")], upload.filename) from None
    return request.form.get("definition", "").replace("\r\n", "\n")


def create_posted(text: str) -> tuple[str, Response | DefinitionError]:
    """Create a study from the posted definition (the YAML editor's and the builder's New
    study): the text and a redirect to its media page, or the text and why it was refused
    (nothing stored). ``text`` is what the page showed, kept if nothing readable was sent."""
    try:
        text = definition_text()
        experiment = studies.create_study(db.session, text, owner=actor(), store=store(), ip=ip())
    except DefinitionError as exc:
        db.session.rollback()
        return text, exc
    note("console.flash.created", slug=experiment.slug)
    return text, redirect(url_for("experimenter.media", slug=experiment.slug), code=303)


def save_posted(
    experiment: Experiment, text: str, endpoint: str
) -> tuple[str, Response | DefinitionError]:
    """Save the posted definition of a study (the definition page's and the builder's): the
    text and a redirect back to ``endpoint``, or the text and why it was refused (nothing
    stored; a new version once people have started)."""
    try:
        text = definition_text()
        saved = studies.save_definition(
            db.session, experiment, text, actor=actor(), store=store(), ip=ip()
        )
    except DefinitionError as exc:
        db.session.rollback()
        return text, exc
    if saved.new_version:
        note("console.flash.new_version", version=saved.experiment.definition_version)
    else:
        note("console.flash.saved")
    return text, redirect(url_for(endpoint, slug=experiment.slug), code=303)


def template_text(name: str) -> str:
    """Return the YAML of the shipped template ``name`` with a slug free on this instance."""
    # Slugs are unique over every study, archived and other people's included.
    taken = set(
        db.session.scalars(
            sa.select(Experiment.slug).where(Experiment.slug.startswith(name, autoescape=True))
        )
    )
    return study_templates.filled(name, taken)


@bp.route("/new", methods=["GET", "POST"])
@login_required
def new_study() -> tuple[str, int] | Response:
    """Create a study from a pasted or uploaded YAML definition, or from a template.

    ``GET ?template=NAME`` fills the editor with a shipped example (a free slug set), so a
    study is made without typing YAML and without JavaScript.
    """
    chosen = request.args.get("template") if request.method == "GET" else None
    text, error, unknown = "", None, None
    if chosen:
        try:
            text = template_text(chosen)
        except study_templates.UnknownTemplate:
            # Answered on the chooser itself (not the console's bare 404 page), so the name
            # asked for is shown beside the templates there are.
            chosen, unknown = None, chosen
    if request.method == "POST":
        text, outcome = create_posted(text)
        if isinstance(outcome, Response):
            return outcome
        error = outcome
    return page(
        "new.html",
        text=text,
        error=error,
        chosen=chosen,
        unknown=unknown,
        templates=study_templates.templates(),
        status=404 if unknown else 422 if error else 200,
    )


@bp.get("/s/<slug>/", endpoint="study")
@login_required
def study_page(slug: str) -> tuple[str, int]:
    """Show a study: state, counts, what is missing, the next steps."""
    experiment = study(slug)
    return page(
        "study.html",
        counts=studies.counts(db.session, experiment),
        by_status=_status_counts([experiment.id]).get(experiment.id, {}),
        missing=missing_clips(db.session, experiment),
        versions=studies.versions_of(db.session, experiment),
        length=studies.session_length_of(db.session, experiment),
    )


@bp.route("/s/<slug>/definition", methods=["GET", "POST"])
@login_required
def definition(slug: str) -> tuple[str, int] | Response:
    """Show the definition in an editor; save it (a new version once people have started)."""
    posting = request.method == "POST"
    experiment = study(slug, "editor" if posting else "viewer", writable=posting)
    text, error = experiment.definition_yaml, None
    if request.method == "POST":
        text, outcome = save_posted(experiment, text, "experimenter.definition")
        if isinstance(outcome, Response):
            return outcome
        error = outcome
    return page(
        "definition.html",
        text=text,
        error=error,
        started=studies.started_count(db.session, experiment),
        versions=studies.versions_of(db.session, experiment),
        status=422 if error else 200,
    )


@bp.get("/s/<slug>/definition/v<int:version>")
@login_required
def definition_version(slug: str, version: int) -> tuple[str, int]:
    """Show an earlier version of the definition (read-only)."""
    experiment = study(slug)
    kept = {v.version: v for v in studies.versions_of(db.session, experiment)}
    if version not in kept:
        raise NotFound("not_found", f"no version {version} of {slug}")
    return page("version.html", version=kept[version])


def _version_number(name: str) -> int:
    """Return a query parameter that names a version (``from``, ``to``) as its number."""
    value = request.args.get(name, "").strip()
    if not value.isdigit():
        raise BadRequest(
            "invalid_parameter", f"{name} must be a version number (1, 2, ...), not {value!r}"
        )
    return int(value)


@bp.get("/s/<slug>/definition/diff")
@login_required
def definition_diff(slug: str) -> tuple[str, int]:
    """Show what changed in the definition from one version to another, line by line."""
    experiment = study(slug)
    old, new = _version_number("from"), _version_number("to")
    texts = studies.version_texts(db.session, experiment)
    for version in (old, new):
        if version not in texts:
            raise NotFound("not_found", f"no version {version} of {slug}")
    lines = diff_lines(texts[old], texts[new], f"v{old}.yaml", f"v{new}.yaml")
    return page("diff.html", old=old, new=new, lines=lines, versions=sorted(texts))


@bp.post("/s/<slug>/archive")
@login_required
def archive(slug: str) -> Response:
    """Archive the study (read-only, hidden) or bring it back."""
    experiment = study(slug, "owner")
    archived = request.form.get("archived") == "1"
    studies.set_archived(db.session, experiment, archived, actor=actor(), ip=ip())
    note("console.flash.archived" if archived else "console.flash.unarchived")
    return redirect(url_for("experimenter.study", slug=slug), code=303)


@bp.route("/s/<slug>/delete", methods=["GET", "POST"])
@login_required
def delete_study(slug: str) -> tuple[str, int] | Response:
    """Confirm, then delete the study with its data and the media no other study uses."""
    experiment = study(slug, "owner")
    if request.method == "POST":
        what = studies.delete_study(
            db.session,
            experiment,
            confirm=request.form.get("confirm", ""),
            store=store(),
            actor=actor(),
            ip=ip(),
        )
        note(
            "console.flash.study_deleted",
            slug=slug,
            participants=what.participants,
            answers=what.answers,
        )
        return redirect(url_for("experimenter.index"), code=303)
    return page("delete_study.html", counts=studies.counts(db.session, experiment))


@bp.get("/s/<slug>/log")
@login_required
def log(slug: str) -> tuple[str, int]:
    """Show the study's audit log: who did what, when."""
    experiment = study(slug)
    return page("log.html", entries=audit.entries(db.session, experiment_slug=experiment.slug))
