"""The GEE fitted from per-cluster sums gives statsmodels' GEE numbers on the same answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import statsmodels.api as sm
import statsmodels.formula.api as smf

from analysis import channels

LEVELS = ["neutral", "happy", "sad", "angry"]


def incongruent(rng: np.random.Generator, n_participants: int) -> pd.DataFrame:
    """Simulated incongruent answers: clusters of unequal size, a participant effect."""
    rows = []
    for person in range(n_participants):
        bias = rng.normal(0, 0.7)
        for _ in range(int(rng.integers(4, 30))):
            a, v = rng.choice(4, size=2, replace=False)
            eta = 0.3 + bias + 0.4 * (v == 1) - 0.5 * (a == 3)
            follows = rng.random() < 1 / (1 + np.exp(-eta))
            rows.append(
                {
                    "participant": f"p{person:03d}",
                    "situation": rng.choice(["correct", "different"]),
                    "audio": LEVELS[a],
                    "visual": LEVELS[v],
                    "response": LEVELS[v] if follows else LEVELS[a],
                }
            )
    df = pd.DataFrame(rows)
    for col in ("audio", "visual"):
        df[col] = pd.Categorical(df[col], categories=LEVELS, ordered=True)
    inc = channels.incongruent_answers(df, audio="audio", visual="visual")
    # A third of the answers follow neither channel, so the score takes -1, 0 and 1.
    neither = rng.random(len(inc)) < 0.3
    inc.loc[neither, ["follow_visual", "follow_audio", "score"]] = 0
    return inc


def statsmodels_gee(formula: str, inc: pd.DataFrame, family) -> object:
    """statsmodels' GEE on every answer, as the report fitted it before."""
    model = smf.gee(
        formula, "participant", inc, family=family, cov_struct=sm.cov_struct.Exchangeable()
    )
    return model.fit(cov_type="bias_reduced")


@pytest.mark.parametrize("seed", [1, 2])
def test_following_logit_matches_statsmodels(seed):
    inc = incongruent(np.random.default_rng(seed), 45)
    ours = channels.following_gee(
        inc, participant="participant", audio="audio", visual="visual", context="situation"
    )
    theirs = statsmodels_gee(
        "follow_visual ~ C(situation) + C(audio) + C(visual)", inc, sm.families.Binomial()
    )
    assert list(ours["term"]) == list(
        theirs.params.index.str.replace("C(", "").str.replace(")[", "[", regex=False)
    )
    np.testing.assert_allclose(ours["estimate"], theirs.params, rtol=0, atol=1e-6)
    np.testing.assert_allclose(ours["se"], theirs.bse, rtol=0, atol=1e-6)
    np.testing.assert_allclose(ours["p"], theirs.pvalues, rtol=0, atol=1e-6)
    assert (ours["note"] == "").all()


def test_mean_score_matches_statsmodels():
    inc = incongruent(np.random.default_rng(3), 30)
    ours = channels.gee_mean_score(inc)
    theirs = statsmodels_gee("score ~ 1", inc, sm.families.Gaussian())
    # Unequal clusters: the exchangeable GEE weights them, so it is not the pooled mean.
    assert abs(ours["D"] - inc["score"].mean()) > 1e-4
    assert ours["D"] == pytest.approx(theirs.params.iloc[0], abs=1e-6)
    half_width = 1.959964 * theirs.bse.iloc[0]
    assert ours["D_t_high"] - ours["D"] == pytest.approx(half_width, abs=1e-6)
    assert ours["p"] == pytest.approx(theirs.pvalues.iloc[0], abs=1e-6)
    assert ours["method"] == "GEE, exchangeable, bias-reduced SE"
