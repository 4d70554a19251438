"""The schema comes from migrations only; the OpenAPI document matches the API routes."""

from __future__ import annotations

from pathlib import Path

from alembic.autogenerate import compare_metadata
from alembic.config import Config
from alembic.migration import MigrationContext
from alembic.script import ScriptDirectory

from app.extensions import db


def test_migrations_and_models_have_not_drifted(app):
    with db.engine.connect() as conn:
        context = MigrationContext.configure(conn, opts={"compare_type": True})
        diff = compare_metadata(context, db.metadata)
    assert diff == [], f"models and migrations differ: {diff}"


def test_every_api_route_is_documented_and_nothing_else(app, client):
    doc = client.get("/api/openapi.json").get_json()
    documented = {(path, method.upper()) for path, ops in doc["paths"].items() for method in ops}
    routes = set()
    for rule in app.url_map.iter_rules():
        if rule.rule.startswith("/api/"):
            for method in rule.methods - {"HEAD", "OPTIONS"}:
                routes.add((rule.rule, method))
    assert routes == documented


def test_documented_error_shape_is_what_the_api_sends(client):
    doc = client.get("/api/openapi.json").get_json()
    required = doc["components"]["schemas"]["Error"]["required"]
    body = client.post("/api/answers", json={}).get_json()
    assert sorted(body) == sorted(required)


def test_healthz_reports_the_database(client):
    response = client.get("/healthz")
    assert response.status_code == 200
    body = response.get_json()
    assert body["status"] == "ok" and body["database"] == "ok"
    migrations = Path(__file__).resolve().parents[2] / "migrations"
    config = Config(str(migrations / "alembic.ini"))
    config.set_main_option("script_location", str(migrations))
    assert body["schema_revision"] == ScriptDirectory.from_config(config).get_current_head()
    assert body["dialect"] in ("sqlite", "postgresql")
