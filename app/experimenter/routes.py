"""Experimenter login and logout (the console's pages are in the modules beside this one)."""

from __future__ import annotations

from flask import (
    current_app,
    flash,
    g,
    redirect,
    render_template,
    request,
    session,
    url_for,
)
from flask_login import login_user, logout_user
from werkzeug.wrappers import Response as WerkzeugResponse

from app.experimenter import bp
from app.extensions import db, limiter
from app.services.accounts import authenticate


@bp.before_request
def _language() -> None:
    g.language = "en"


@bp.route("/login", methods=["GET", "POST"])
@limiter.limit("5 per minute", methods=["POST"])
def login() -> str | WerkzeugResponse:
    """Show the login form; log in on a right password."""
    if request.method == "POST":
        user = authenticate(
            db.session, request.form.get("username", ""), request.form.get("password", "")
        )
        if user is not None:
            session.clear()  # a fresh session at login: no fixation of a pre-login cookie
            login_user(user)
            return redirect(url_for("experimenter.index"), code=303)
        flash("Wrong user name or password.")
        current_app.logger.info("failed login for %r", request.form.get("username", "")[:64])
    return render_template("experimenter/login.html")


@bp.post("/logout")
def logout() -> WerkzeugResponse:
    """Log out."""
    logout_user()
    session.clear()
    return redirect(url_for("experimenter.login"), code=303)
