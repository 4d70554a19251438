"""The cookie session, which the participant JSON API does without.

The API is authenticated by the token in its ``X-Avlab-Token`` header, never by a cookie, so
its requests get Flask's null session: no cookie is read, verified or written (that was about
a twentieth of an answer's CPU), and code that tried to keep state in a cookie there would
fail loudly instead of working by accident.
"""

from __future__ import annotations

from flask import Flask, Request
from flask.sessions import SecureCookieSession, SecureCookieSessionInterface

API_PREFIX = "/api/"


class CookieSessionOutsideApi(SecureCookieSessionInterface):
    """Flask's signed-cookie session for pages, the null session for the JSON API."""

    def open_session(self, app: Flask, request: Request) -> SecureCookieSession | None:
        """Return the null session for an API request, else the cookie's session."""
        if request.path.startswith(API_PREFIX):
            return self.make_null_session(app)
        return super().open_session(app, request)
