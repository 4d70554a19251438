"""The core package imports neither Flask nor SQLAlchemy nor pandas, and nothing of the app."""

from __future__ import annotations

import json
import subprocess
import sys

from tests.conftest import ROOT

CORE_MODULES = (
    "avlab_core",
    "avlab_core.definition",
    "avlab_core.design",
    "avlab_core.kinds",
    "avlab_core.export_contract",
)


def test_importing_the_core_loads_no_web_database_or_dataframe_library():
    code = (
        "import importlib, json, sys\n"
        f"for name in {CORE_MODULES!r}: importlib.import_module(name)\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    loaded = {name.split(".")[0] for name in json.loads(result.stdout)}
    assert not loaded & {"flask", "sqlalchemy", "flask_sqlalchemy", "pandas", "werkzeug"}
    assert not loaded & {"app", "analysis", "synthesis"}


def test_the_core_loads_and_plans_the_tutor_study_on_its_own():
    code = (
        "from pathlib import Path\n"
        "from avlab_core.definition import load_definition\n"
        "from avlab_core.design import build_plan\n"
        "d = load_definition(Path('examples/tutor/experiment.yaml').read_text())\n"
        "plan = build_plan(d, seed=7, participant_index=0)\n"
        "print(len(plan.items))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    )
    assert int(result.stdout) > 48
