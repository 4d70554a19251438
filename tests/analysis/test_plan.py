"""``avlab plan``: power of each planned test from a pilot, checked against exact binomial power."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from analysis.definition import read_definition
from analysis.errors import AnalysisInputError
from analysis.power import exact_binomial_power, parse_targets
from analysis.report.planning import plan_export
from analysis.synthetic import simulate_study

N_GRID = list(range(5, 61))
SIMULATIONS = 4000
KNOWN = {"happy": 0.75, "angry": 0.85}  # share of the pilot choosing the bimodal clip


@pytest.fixture(scope="module")
def plan(tmp_path_factory, request):
    tmp = tmp_path_factory.mktemp("plan")
    definition = read_definition(
        request.config.rootpath / "tests" / "data" / "export_tutor" / "experiment.yaml"
    )
    answers, participants = simulate_study(
        definition, n_participants=40, rng=np.random.default_rng(3)
    )
    pairwise = answers["kind"] == "pairwise"
    for pair, share in KNOWN.items():
        rows = answers.index[pairwise & (answers["pair"] == pair)]
        bimodal = np.arange(len(rows)) < round(share * len(rows))
        chosen = np.where(bimodal, f"{pair}_bimodal", f"{pair}_unimodal")
        answers.loc[rows, ["response", "chosen"]] = np.column_stack([chosen, chosen])
        answers.loc[rows, "chosen_condition"] = np.where(bimodal, "bimodal", "unimodal")
    pilot = tmp / "pilot"
    pilot.mkdir()
    answers.to_csv(pilot / "answers.csv", index=False)
    participants.to_csv(pilot / "participants.csv", index=False)
    (pilot / "experiment.yaml").write_text(definition.source, encoding="utf-8")
    out = tmp / "out"
    plan_export(
        pilot,
        out,
        targets=parse_targets(["preference:sad=0.8"]),
        n_values=N_GRID,
        simulations=SIMULATIONS,
        seed=11,
    )
    return out


def test_power_of_a_preference_pair_matches_the_exact_binomial_power(plan):
    power = pd.read_csv(plan / "tables" / "power.csv")
    assert list(power.columns) == ["test", "n", "power", "low", "high"]
    summary = pd.read_csv(plan / "tables" / "power_summary.csv").set_index("test")
    for pair, share in {**KNOWN, "sad": 0.8}.items():
        curve = power.loc[power["test"] == f"preference:{pair}"].set_index("n")["power"]
        exact = pd.Series({n: exact_binomial_power(share, n) for n in N_GRID})
        error = np.sqrt(exact * (1 - exact) / SIMULATIONS)
        # Every point within 4 simulation standard errors of the exact power.
        assert (np.abs(curve - exact) <= 4 * error + 1e-9).all(), pair
        for level, column in ((0.8, "n_80"), (0.9, "n_90")):
            exact_n = int(exact.index[exact >= level].min())
            simulated = int(summary.loc[f"preference:{pair}", column])
            # Binomial power is a sawtooth in N: the simulated N is the exact one, or one
            # that differs only where the exact power is within the simulation's error of
            # the level (reached at the simulated N, not clearly reached before it).
            below = exact[exact.index < simulated]
            assert exact[simulated] >= level - 4 * error[simulated], (pair, level, simulated)
            assert (below < level + 4 * error[below.index]).all(), (pair, level, simulated)
            assert abs(simulated - exact_n) <= 5, (pair, level, simulated, exact_n)
    assert summary.loc["preference:sad", "source"] == "target"
    assert summary.loc["preference:happy", "effect"] == pytest.approx(0.75)


def test_plan_writes_every_planned_test_the_figure_and_the_seed(plan):
    summary = pd.read_csv(plan / "tables" / "power_summary.csv")
    assert {"context", "dominance", "recognition:sad"} <= set(summary["test"])
    assert (plan / "figures" / "power.png").read_bytes()[:4] == b"\x89PNG"
    meta = json.loads((plan / "metadata.json").read_text(encoding="utf-8"))
    assert meta["seed"] == 11 and meta["simulations"] == SIMULATIONS
    assert meta["targets"] == {"preference:sad": 0.8} and meta["n_values"] == N_GRID


def test_bad_target_is_named():
    with pytest.raises(AnalysisInputError, match="loudness"):
        parse_targets(["loudness=3"])
    with pytest.raises(AnalysisInputError, match="lots"):
        parse_targets(["preference=lots"])
