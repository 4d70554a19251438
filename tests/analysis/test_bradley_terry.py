"""Preference with three or more conditions (Bradley-Terry) and first-shown effects per pair."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest
from scipy import special

from analysis.errors import InsufficientDataError
from analysis.preference import bradley_terry, comparisons, order_effects

STRENGTH = {"bimodal": 0.0, "audio_only": -0.8, "face_only": -1.6}


def _choices(n_participants: int, rng: np.random.Generator) -> tuple[pd.DataFrame, dict]:
    pairs = {}
    for a, b in itertools.combinations(STRENGTH, 2):
        for emotion in ("happy", "sad"):
            pairs[f"{emotion}_{a}_{b}"] = {f"{emotion}_{a}": a, f"{emotion}_{b}": b}
    rows = []
    for i in range(n_participants):
        for pid, sides in pairs.items():
            (sa, ca), (sb, cb) = sides.items()
            win_a = rng.random() < special.expit(STRENGTH[ca] - STRENGTH[cb])
            first = sa if rng.random() < 0.5 else sb
            chosen = sa if win_a else sb
            rows.append(
                {
                    "participant": f"p{i}",
                    "pair": pid,
                    "first": first,
                    "chosen": chosen,
                    "chosen_condition": sides[chosen],
                }
            )
    return pd.DataFrame(rows), pairs


def test_bradley_terry_recovers_known_strengths_with_intervals():
    df, pairs = _choices(150, np.random.default_rng(4))
    table = bradley_terry(comparisons(df, stimulus_conditions=pairs), conditions=list(STRENGTH))
    table = table.set_index("condition")
    assert table.loc["bimodal", "strength"] == 0 and table.loc["bimodal", "se"] == 0
    for condition, truth in STRENGTH.items():
        assert table.loc[condition, "low"] <= truth <= table.loc[condition, "high"], condition
    assert table.loc["face_only", "p"] < 0.001
    assert table.loc["audio_only", "wins"] + table.loc["face_only", "wins"] + table.loc[
        "bimodal", "wins"
    ] == len(df)


def test_bradley_terry_of_two_conditions_is_the_logit_of_the_share():
    # 21 of 30 choices for b: the one strength difference is logit(.7) = 0.847 (methods, 5).
    df = pd.DataFrame(
        {
            "participant": [f"p{i}" for i in range(30)],
            "winner": ["b"] * 21 + ["a"] * 9,
            "loser": ["a"] * 21 + ["b"] * 9,
        }
    )
    extra = pd.DataFrame({"participant": ["q1", "q2"], "winner": ["c", "a"], "loser": ["a", "c"]})
    table = bradley_terry(pd.concat([df, extra]), conditions=["a", "b", "c"]).set_index("condition")
    assert table.loc["b", "strength"] == pytest.approx(np.log(21 / 9), abs=1e-6)
    with pytest.raises(InsufficientDataError, match="never"):
        losing = pd.DataFrame({"participant": ["q3"], "winner": ["a"], "loser": ["c"]})
        bradley_terry(pd.concat([df, losing]), conditions=["a", "b", "c"])


def test_order_effects_per_pair():
    df, pairs = _choices(40, np.random.default_rng(9))
    effects = order_effects(df, stimulus_conditions=pairs, target="bimodal")
    assert len(effects) == 4  # the pairs with a bimodal side
    for row in effects.itertuples():
        part = df.loc[df["pair"] == row.pair]
        first_bimodal = part["first"].map(pairs[row.pair]) == "bimodal"
        chose = part["chosen_condition"] == "bimodal"
        assert row.n_first == first_bimodal.sum()
        assert row.percent_when_first == pytest.approx(100 * chose[first_bimodal].mean())
        assert 0 <= row.p <= 1
