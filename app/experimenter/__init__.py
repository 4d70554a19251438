"""The experimenter console: studies, media, pilots, recruitment, monitor, data, team, audit."""

from flask import Blueprint

bp = Blueprint("experimenter", __name__)
URL_PREFIX = "/console"  # where the app mounts the console (its error pages are the console's)

# The views attach themselves to bp; one module per group of pages.
from app.experimenter import (  # noqa: E402,F401
    audit_pages,
    builder_pages,
    common,
    data_pages,
    media_pages,
    monitor_pages,
    pilot_pages,
    recruitment_pages,
    routes,
    studies,
    team_pages,
)
