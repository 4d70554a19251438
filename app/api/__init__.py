"""The participant JSON API (described by /api/openapi.json)."""

from flask import Blueprint

bp = Blueprint("api", __name__)

from app.api import routes  # noqa: E402,F401  (routes attach themselves to bp)
