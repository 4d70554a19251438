"""Experimenter pages (login and a first overview; the full console comes later)."""

from flask import Blueprint

bp = Blueprint("experimenter", __name__)

from app.experimenter import routes  # noqa: E402,F401  (routes attach themselves to bp)
