"""Console pages of the team: a study's shares, and the administrator's accounts page."""

from __future__ import annotations

from flask import abort, redirect, request, url_for
from flask_login import login_required
from werkzeug.wrappers import Response

from app.experimenter import bp
from app.experimenter.common import actor, ip, note, page, study
from app.extensions import db
from app.services import access, account_admin, audit


@bp.get("/s/<slug>/team")
@login_required
def team(slug: str) -> tuple[str, int]:
    """Show who has access to the study."""
    experiment = study(slug)
    return page(
        "team.html", shares=access.shares_of(db.session, experiment), owner=experiment.owner
    )


@bp.post("/s/<slug>/team")
@login_required
def share(slug: str) -> Response:
    """Share the study with an account as editor or viewer."""
    experiment = study(slug, "owner")
    username = request.form.get("username", "").strip()
    access.share(
        db.session, experiment, username, request.form.get("role", ""), actor=actor(), ip=ip()
    )
    note("console.flash.shared", user=username)
    return redirect(url_for("experimenter.team", slug=slug), code=303)


@bp.post("/s/<slug>/team/remove")
@login_required
def unshare(slug: str) -> Response:
    """Take a share away."""
    experiment = study(slug, "owner")
    username = request.form.get("username", "")
    access.unshare(db.session, experiment, username, actor=actor(), ip=ip())
    note("console.flash.unshared", user=username)
    return redirect(url_for("experimenter.team", slug=slug), code=303)


def _admin() -> None:
    if not actor().is_admin:
        abort(404)


@bp.get("/accounts")
@login_required
def accounts() -> tuple[str, int]:
    """The administrator's page: every account, create, disable, reset a password."""
    _admin()
    entries = [e for e in audit.entries(db.session, limit=400) if e.action.startswith("account.")]
    return page("accounts.html", users=account_admin.accounts(db.session), entries=entries[:50])


@bp.post("/accounts")
@login_required
def create_account() -> Response:
    """Create an account."""
    _admin()
    username = request.form.get("username", "").strip()
    account_admin.create_account(
        db.session,
        username,
        request.form.get("password", ""),
        admin=request.form.get("admin") == "1",
        actor=actor(),
        ip=ip(),
    )
    note("console.flash.account_created", user=username)
    return redirect(url_for("experimenter.accounts"), code=303)


@bp.post("/accounts/<int:user_id>/disabled")
@login_required
def disable_account(user_id: int) -> Response:
    """Disable or enable an account."""
    _admin()
    disabled = request.form.get("disabled") == "1"
    user = account_admin.set_disabled(db.session, user_id, disabled, actor=actor(), ip=ip())
    note("console.flash.disabled" if disabled else "console.flash.enabled", user=user.username)
    return redirect(url_for("experimenter.accounts"), code=303)


@bp.post("/accounts/<int:user_id>/password")
@login_required
def reset_password(user_id: int) -> Response:
    """Give an account a new password."""
    _admin()
    user = account_admin.reset_password(
        db.session, user_id, request.form.get("password", ""), actor=actor(), ip=ip()
    )
    note("console.flash.password_reset", user=user.username)
    return redirect(url_for("experimenter.accounts"), code=303)
