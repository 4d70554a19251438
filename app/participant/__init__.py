"""Participant pages: personal and open links, consent, demographics, the runner, the end."""

from flask import Blueprint

bp = Blueprint("participant", __name__)

from app.participant import routes  # noqa: E402,F401  (routes attach themselves to bp)
