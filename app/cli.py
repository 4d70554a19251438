"""The ``avlab`` command: Flask's CLI group with avlab's commands on it.

Every maintenance task is a subcommand here; each command's docstring is its ``--help``.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

import click
import sqlalchemy as sa
from flask import Flask, current_app
from flask.cli import FlaskGroup, with_appcontext

from app import ROOT, create_app
from app.extensions import db
from app.media import MediaStore
from app.models import Experiment, User
from avlab_core.definition import DefinitionError

DEMO_DEFINITION = ROOT / "examples" / "tutor" / "experiment.yaml"


def _create_app() -> Flask:
    return create_app()


@click.group(
    cls=FlaskGroup,
    create_app=_create_app,
    add_default_commands=True,
    add_version_option=False,
    set_debug_flag=False,
)
def main() -> None:
    """avlab: perception experiments on audio-visual speech."""


def _experiment(slug: str) -> Experiment:
    experiment = db.session.scalar(sa.select(Experiment).where(Experiment.slug == slug))
    if experiment is None:
        raise click.ClickException(
            f"no experiment with slug {slug!r} (import it with: avlab import-experiment FILE)"
        )
    return experiment


def _base_url(base_url: str | None) -> str:
    return (base_url or os.environ.get("AVLAB_BASE_URL") or "http://127.0.0.1:5000").rstrip("/")


def upgrade_database() -> None:
    """Apply every Alembic migration to the configured database."""
    from flask_migrate import upgrade

    upgrade(directory=str(ROOT / "migrations"))


@main.command("init-db")
@with_appcontext
def init_db() -> None:
    """Create or upgrade the database schema (applies the Alembic migrations)."""
    upgrade_database()
    click.echo(f"database ready: {db.engine.url.render_as_string(hide_password=True)}")


def _read_password() -> str:
    if sys.stdin.isatty():
        return click.prompt("Password", hide_input=True, confirmation_prompt=True)
    return sys.stdin.readline().rstrip("\n")


@main.command("create-user")
@click.argument("name")
@with_appcontext
def create_user(name: str) -> None:
    """Create an experimenter account (password prompted, or read from standard input)."""
    from app.services.accounts import AccountError
    from app.services.accounts import create_user as make

    try:
        user = make(db.session, name, _read_password())
    except AccountError as exc:
        raise click.ClickException(str(exc)) from exc
    click.echo(f"created experimenter {user.username!r}")


def _owner(name: str | None) -> User:
    users = db.session.scalars(sa.select(User).order_by(User.id)).all()
    if name:
        match = [u for u in users if u.username == name]
        if not match:
            raise click.ClickException(f"no experimenter {name!r} (avlab create-user {name})")
        return match[0]
    if len(users) == 1:
        return users[0]
    if not users:
        raise click.ClickException("no experimenter account yet: avlab create-user NAME")
    raise click.ClickException("several experimenters exist: say which with --owner NAME")


@main.command("import-experiment")
@click.argument("file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--owner", help="Experimenter who owns it (default: the only account).")
@with_appcontext
def import_experiment(file: Path, owner: str | None) -> None:
    """Validate a YAML definition, store its media and create (or update) the experiment."""
    from app.services.experiments import ImportRefused
    from app.services.experiments import import_experiment as do_import

    store = MediaStore(Path(current_app.config["MEDIA_FOLDER"]))
    try:
        result = do_import(db.session, file, owner=_owner(owner), store=store)
    except (DefinitionError, ImportRefused) as exc:
        db.session.rollback()
        raise click.ClickException(str(exc)) from exc
    verb = "imported" if result.created else "updated"
    click.echo(
        f"{verb} {result.experiment.slug!r}: {result.clips} clips, {result.media_files} media files"
    )
    for list_id, n in result.balance.items():
        click.echo(f"list {list_id}: every {n} participant(s) complete the counterbalancing")
    for warning in result.warnings:
        click.echo(f"warning: {warning}", err=True)


@main.command("make-participants")
@click.argument("slug")
@click.argument("n", type=click.IntRange(1, 100_000))
@click.option(
    "--out",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Also write the links to this CSV file.",
)
@click.option("--base-url", help="Public address of the server (default $AVLAB_BASE_URL).")
@with_appcontext
def make_participants(slug: str, n: int, out: Path | None, base_url: str | None) -> None:
    """Create N personal participant links and print them (one per line)."""
    from app.services.participants import create_participants

    made = create_participants(db.session, _experiment(slug), n)
    base = _base_url(base_url)
    lines = [(p.public_id, f"{base}/p/{p.token}") for p in made]
    if out:
        out.write_text("participant,link\n" + "".join(f"{a},{b}\n" for a, b in lines))
    for public_id, link in lines:
        click.echo(f"{public_id}\t{link}")


@main.command("make-link")
@click.argument("slug")
@click.option("--quota", type=click.IntRange(1), help="Stop minting after this many.")
@click.option("--base-url", help="Public address of the server (default $AVLAB_BASE_URL).")
@with_appcontext
def make_link(slug: str, quota: int | None, base_url: str | None) -> None:
    """Create an open recruitment link that gives each visitor a new participant session."""
    from app.services.participants import create_recruitment_link

    link = create_recruitment_link(db.session, _experiment(slug), quota)
    click.echo(f"{_base_url(base_url)}/join/{link.token}")


@main.command("export")
@click.argument("slug")
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path))
@with_appcontext
def export(slug: str, out: Path) -> None:
    """Write the experiment's tidy export folder (answers.csv, participants.csv, ...)."""
    from app.export import write_export

    for f in write_export(db.session, _experiment(slug), out):
        rows = "" if f.rows is None else f" ({f.rows} rows)"
        click.echo(f"wrote {out / f.name}{rows}")


@main.command("analyze")
@click.argument("slug", required=False)
@click.option(
    "--csv",
    "csv_dir",
    type=click.Path(exists=True, file_okay=False, path_type=Path),
    help="Analyse an export folder instead of the database.",
)
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path))
@click.option("--audio-factor")
@click.option("--visual-factor")
@click.option("--context-factor")
@click.option("--seed", type=int, default=20261211, show_default=True)
@with_appcontext
def analyze(
    slug: str | None,
    csv_dir: Path | None,
    out: Path,
    audio_factor: str | None,
    visual_factor: str | None,
    context_factor: str | None,
    seed: int,
) -> None:
    """Regenerate every table and figure of a study (from the database or an export)."""
    from analysis.errors import AnalysisInputError
    from analysis.report import analyze_export
    from app.export import write_export

    if (slug is None) == (csv_dir is None):
        raise click.UsageError("give either SLUG (from the database) or --csv EXPORT_DIR")
    with tempfile.TemporaryDirectory(prefix="avlab-analyze-") as tmp:
        source = csv_dir
        if source is None:
            source = Path(tmp) / "export"
            write_export(db.session, _experiment(slug or ""), source)
        try:
            written = analyze_export(
                source,
                out,
                audio_factor=audio_factor,
                visual_factor=visual_factor,
                context_factor=context_factor,
                seed=seed,
                progress=lambda msg: click.echo(f"  {msg}", err=True),
            )
        except AnalysisInputError as exc:
            raise click.ClickException(str(exc)) from exc
    for path in written:
        click.echo(f"wrote {path}")


@main.command("serve")
@click.option("--host", default="127.0.0.1", show_default=True)
@click.option("--port", default=5000, show_default=True, type=int)
@click.option("--threads", default=8, show_default=True, type=int)
@with_appcontext
def serve(host: str, port: int, threads: int) -> None:
    """Serve avlab with the production WSGI server (waitress)."""
    serve_app(current_app._get_current_object(), host, port, threads)  # type: ignore[attr-defined]


def serve_app(app: Flask, host: str, port: int, threads: int = 8) -> None:
    """Run waitress on the app until interrupted."""
    from waitress import serve as waitress_serve

    click.echo(f"avlab serving on http://{host}:{port}/ (Ctrl+C stops)")
    waitress_serve(
        app,
        host=host,
        port=port,
        threads=threads,
        ident="avlab",
        clear_untrusted_proxy_headers=True,
    )


@main.command("demo")
@click.option("--host", default="127.0.0.1", show_default=True)
@click.option("--port", default=5000, show_default=True, type=int)
@click.option("--participants", default=5, show_default=True, type=click.IntRange(1, 1000))
@click.option(
    "--placeholders",
    is_flag=True,
    help="Use placeholder video clips instead of the talking-head stimuli.",
)
@click.option("--no-serve", is_flag=True, help="Set everything up, print the links, exit.")
def demo(host: str, port: int, participants: int, placeholders: bool, no_serve: bool) -> None:
    """Fresh demo database, the tutor study imported with its media, links printed, served."""
    from app.demo import make_placeholder_media, with_placeholder_media
    from app.services.accounts import create_user as make_user
    from app.services.experiments import import_experiment as do_import
    from app.services.participants import create_participants, create_recruitment_link
    from avlab_core.definition import load_definition

    probe = create_app()
    demo_dir = Path(probe.instance_path) / "demo"
    if demo_dir.exists():
        shutil.rmtree(demo_dir)
    demo_dir.mkdir(parents=True)
    app = create_app(
        {
            "SQLALCHEMY_DATABASE_URI": f"sqlite:///{demo_dir / 'avlab-demo.sqlite3'}",
            "MEDIA_FOLDER": str(demo_dir / "media"),
        }
    )
    study_dir = demo_dir / "tutor"
    study_dir.mkdir()
    text = DEMO_DEFINITION.read_text(encoding="utf-8")
    if placeholders:
        text = with_placeholder_media(text)
        click.echo("making placeholder clips...")
        made = make_placeholder_media(load_definition(text), study_dir)
    else:
        from synthesis.tutor import generate_tutor

        click.echo("making the talking-head stimuli (eSpeak NG voices, articulatory models)...")
        made = generate_tutor(study_dir / "media")
    click.echo(f"  {len(made)} files")
    (study_dir / "experiment.yaml").write_text(text, encoding="utf-8")
    base = f"http://{host}:{port}"
    with app.app_context():
        upgrade_database()
        owner = make_user(db.session, "demo", "demo-password")
        result = do_import(
            db.session,
            study_dir / "experiment.yaml",
            owner=owner,
            store=MediaStore(Path(app.config["MEDIA_FOLDER"])),
        )
        people = create_participants(db.session, result.experiment, participants)
        link = create_recruitment_link(db.session, result.experiment)
        click.echo(f"\nexperiment {result.experiment.slug!r}: {result.clips} clips imported")
        click.echo("participant links:")
        for p in people:
            click.echo(f"  {p.public_id}  {base}/p/{p.token}")
        click.echo(f"open recruitment link: {base}/join/{link.token}")
        click.echo(f"console: {base}/console/ (user demo, password demo-password)")
        click.echo(f"database: {demo_dir / 'avlab-demo.sqlite3'}")
    if not no_serve:
        serve_app(app, host, port)


def register_synthesis_commands(group: click.Group) -> None:
    """Add the stimulus-synthesis commands (plain click commands kept beside their code)."""
    from synthesis import cli_model, cli_tutor

    for command in (
        cli_model.simulate_corpus,
        cli_model.train_model_command,
        cli_model.ship_models,
        cli_tutor.generate_tutor,
        cli_tutor.render_video,
        cli_tutor.make_head_clip,
    ):
        group.add_command(command)


register_synthesis_commands(main)
