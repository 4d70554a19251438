"""Experimenter login and logout (the console's pages are in the modules beside this one)."""

from __future__ import annotations

import time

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
from flask_login import current_user, login_user, logout_user
from werkzeug.wrappers import Response as WerkzeugResponse

from app.experimenter import bp
from app.extensions import db, limiter
from app.services import accounts

# Keys of the console session cookie: the account's session version and the time of last use.
SESSION_VERSION = "_avlab_sv"
SESSION_SEEN = "_avlab_seen"


def _login_limit() -> str:
    return current_app.config["RATELIMIT_LOGIN"]


def _login_key() -> str:
    """Count login attempts per account and client address (behind the trusted proxy)."""
    return f"login:{request.form.get('username', '')[:64]}|{request.remote_addr}"


@bp.before_request
def _language() -> None:
    g.language = "en"


@bp.route("/login", methods=["GET", "POST"])
@limiter.limit(_login_limit, methods=["POST"], key_func=_login_key)
def login() -> str | WerkzeugResponse:
    """Show the login form; log in on a right password."""
    if request.method == "POST":
        policy = accounts.LoginPolicy(
            current_app.config["LOGIN_LOCK_AFTER"], current_app.config["LOGIN_LOCK_SECONDS"]
        )
        user = accounts.authenticate(
            db.session,
            request.form.get("username", ""),
            request.form.get("password", ""),
            ip=request.remote_addr,
            policy=policy,
        )
        if user is not None:
            session.clear()  # a fresh session at login: no fixation of a pre-login cookie
            login_user(user)
            session[SESSION_VERSION] = user.session_version
            session[SESSION_SEEN] = int(time.time())
            return redirect(url_for("experimenter.index"), code=303)
        # One message for a wrong name, a wrong password and a locked account alike.
        flash("Wrong user name or password, or too many attempts: wait a few minutes.")
    return render_template("experimenter/login.html")


@bp.post("/logout")
def logout() -> WerkzeugResponse:
    """Log out: this account's session cookies stop working everywhere."""
    if current_user.is_authenticated:
        accounts.end_sessions(db.session, current_user, ip=request.remote_addr)
    logout_user()
    session.clear()
    return redirect(url_for("experimenter.login"), code=303)
