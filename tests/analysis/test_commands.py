"""The analysis commands on the ``avlab`` group: compare and plan, from files and the database."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
from click.testing import CliRunner
from flask.cli import ScriptInfo

from app.cli import main

EXPORT = Path(__file__).resolve().parents[1] / "data" / "export_tutor"


def _invoke(app, *args: str):
    return CliRunner().invoke(main, list(args), obj=ScriptInfo(create_app=lambda: app))


def test_compare_two_slugs_from_the_database(app, tutor, participants, tmp_path):
    rng = np.random.default_rng(2)
    labels = ["angry", "neutral", "happy", "sad"]
    for _ in range(2):
        participants.complete(
            participants.started(tutor),
            choose=lambda doc, item: (
                labels[rng.integers(4)] if item["kind"] == "forced_choice" else None
            ),
        )
    out = tmp_path / "out"
    run = _invoke(app, "compare", "tutor", "tutor", "--out", str(out), "--seed", "3")
    assert run.exit_code == 0, run.output
    cm = pd.read_csv(out / "tables" / "compare_confusion.csv")
    assert cm.groupby(["audio", "visual"])["n_a"].first().sum() == 2 * 48
    assert (cm["difference"] == 0).all() and (cm["p"] == 1).all()
    assert (out / "report.html").exists() and (out / "figures" / "compare_heatmap.png").exists()
    missing = _invoke(app, "compare", "tutor", "nosuch", "--out", str(tmp_path / "x"))
    assert missing.exit_code == 1 and "nosuch" in missing.output


def test_plan_and_its_flags_through_the_command(app, tmp_path):
    out = tmp_path / "plan"
    args = ["plan", "--csv", str(EXPORT), "--out", str(out), "--simulations", "200"]
    run = _invoke(app, *args, "--n-max", "30", "--target", "preference:sad=0.9")
    assert run.exit_code == 0, run.output
    power = pd.read_csv(out / "tables" / "power.csv")
    assert sorted(power["n"].unique()) == [5, 10, 15, 20, 25, 30]
    assert "preference:sad" in set(power["test"])
    bad = _invoke(app, *args, "--target", "loudness=2")
    assert bad.exit_code == 2 and "loudness" in bad.output
    wrong = _invoke(app, *args, "--visual-factor", "face")
    assert wrong.exit_code == 1 and "--visual-factor 'face'" in wrong.output


def test_compare_takes_the_role_flags(app, tmp_path):
    out = tmp_path / "swapped"
    run = _invoke(
        app,
        "compare",
        str(EXPORT),
        str(EXPORT),
        "--out",
        str(out),
        "--audio-factor",
        "visual",
        "--visual-factor",
        "audio",
    )
    assert run.exit_code == 0, run.output
    cm = pd.read_csv(out / "tables" / "compare_confusion.csv")
    assert (cm["difference"] == 0).all()
    meta = json.loads((out / "metadata.json").read_text(encoding="utf-8"))
    assert meta["roles"] == {"audio": "visual", "visual": "audio", "context": "situation"}
    wrong = _invoke(
        app, "compare", str(EXPORT), str(EXPORT), "--out", str(out), "--context-factor", "scene"
    )
    assert wrong.exit_code == 1 and "--context-factor 'scene'" in wrong.output
