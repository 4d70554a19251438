"""Operational routes: health check and the content-addressed media files."""

from flask import Blueprint

bp = Blueprint("main", __name__)

from app.main import routes  # noqa: E402,F401  (routes attach themselves to bp)
