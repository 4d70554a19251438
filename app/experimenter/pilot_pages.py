"""Console pages to pilot a study and preview a trial with the participants' own runner."""

from __future__ import annotations

from flask import redirect, request, url_for
from flask_login import login_required
from werkzeug.wrappers import Response

from app.experimenter import bp
from app.experimenter.common import actor, ip, note, page, study
from app.extensions import db
from app.services import pilot as pilot_svc
from app.services.definitions import definition_of
from app.services.uploads import missing_clips


@bp.get("/s/<slug>/pilot")
@login_required
def pilot(slug: str) -> tuple[str, int]:
    """List the trials to preview; start a pilot session; wipe the pilots."""
    experiment = study(slug)
    definition = definition_of(experiment)
    missing = {m.clip_id for m in missing_clips(db.session, experiment)}
    blocks = [
        (
            block,
            [
                (trial, not (set(definition.clips_of(trial)) & missing))
                for trial in definition.trials[block.id]
            ],
        )
        for block in definition.spec.blocks
    ]
    return page("pilot.html", blocks=blocks, missing=missing)


@bp.post("/s/<slug>/pilot/start")
@login_required
def pilot_start(slug: str) -> Response:
    """Start a pilot session of the whole study and open it."""
    experiment = study(slug, "editor", writable=True)
    participant = pilot_svc.start_pilot(db.session, experiment, actor=actor(), ip=ip())
    return redirect(url_for("participant.landing", token=participant.token), code=303)


@bp.post("/s/<slug>/pilot/preview")
@login_required
def preview(slug: str) -> Response:
    """Open one trial in the participants' runner (a pilot session of one trial)."""
    experiment = study(slug, "editor", writable=True)
    participant = pilot_svc.preview_trial(
        db.session,
        experiment,
        request.form.get("block", ""),
        request.form.get("trial", ""),
        actor=actor(),
        ip=ip(),
    )
    return redirect(url_for("participant.landing", token=participant.token), code=303)


@bp.post("/s/<slug>/pilot/wipe")
@login_required
def pilot_wipe(slug: str) -> Response:
    """Delete every pilot and preview session with their answers."""
    experiment = study(slug, "editor")
    sessions, answers = pilot_svc.wipe_pilots(db.session, experiment, actor=actor(), ip=ip())
    note("console.flash.pilots_wiped", sessions=sessions, answers=answers)
    return redirect(url_for("experimenter.pilot", slug=slug), code=303)
