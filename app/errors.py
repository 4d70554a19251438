"""Error answers: ``{"error": CODE, "message": TEXT}`` under /api, readable pages elsewhere.

Every failed request rolls the session back, so a bad request never changes what is stored.
"""

from __future__ import annotations

from flask import Flask, Response, current_app, jsonify, render_template, request
from flask_wtf.csrf import CSRFError
from sqlalchemy import exc as sa_exc
from werkzeug.exceptions import HTTPException

# What a database that cannot be reached raises: a refused or dropped connection, a pool with
# no connection left, SQLite's write lock held past the busy timeout.
UNAVAILABLE = (sa_exc.OperationalError, sa_exc.InterfaceError, sa_exc.TimeoutError)
RETRY_AFTER_S = 5


class ApiError(Exception):
    """A refused request: HTTP status, a stable machine-readable code, a readable message."""

    def __init__(self, status: int, code: str, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.code = code
        self.message = message


def _wants_json() -> bool:
    return request.path.startswith("/api/") or request.path == "/healthz"


def _answer(status: int, code: str, message: str) -> tuple[Response | str, int]:
    from app.extensions import db

    try:
        db.session.rollback()
    except sa_exc.SQLAlchemyError:  # the connection is gone; the pool replaces it
        db.session.invalidate()
    if _wants_json():
        return jsonify(error=code, message=message), status
    return render_template("error.html", status=status, code=code, message=message), status


def register(app: Flask) -> None:
    """Install the handlers on the app."""

    @app.errorhandler(ApiError)
    def api_error(exc: ApiError) -> tuple[Response | str, int]:
        return _answer(exc.status, exc.code, exc.message)

    @app.errorhandler(CSRFError)
    def csrf_error(exc: CSRFError) -> tuple[Response | str, int]:
        return _answer(403, "csrf_failed", exc.description or "The form's CSRF token is missing.")

    @app.errorhandler(HTTPException)
    def http_error(exc: HTTPException) -> tuple[Response | str, int]:
        code = (exc.name or "error").lower().replace(" ", "_").replace("'", "")
        return _answer(exc.code or 500, code, exc.description or exc.name or "error")

    @app.errorhandler(sa_exc.DBAPIError)
    def database_error(exc: sa_exc.DBAPIError) -> tuple[Response | str, int]:
        if isinstance(exc, UNAVAILABLE) or exc.connection_invalidated:
            # The commit may or may not have happened: never claim either. Clients resend
            # (an answer carries its idempotency key, so it is stored once whatever happened).
            current_app.logger.warning(
                "database unavailable on %s %s: %s",
                request.method,
                request.path,
                type(exc.orig).__name__,
            )
            response, status = _answer(
                503,
                "unavailable",
                "The database cannot be reached right now; send the request again in a few "
                "seconds (an answer sent twice is stored once).",
            )
            response = current_app.make_response((response, status))
            response.headers["Retry-After"] = str(RETRY_AFTER_S)
            return response, status
        return unexpected(exc)

    @app.errorhandler(Exception)
    def unexpected(exc: Exception) -> tuple[Response | str, int]:
        current_app.logger.exception("unhandled error on %s %s", request.method, request.path)
        return _answer(
            500,
            "internal_error",
            "Something went wrong on the server; send the request again (an answer sent twice "
            "is stored once).",
        )
