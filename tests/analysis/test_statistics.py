"""Each statistic against scipy/statsmodels or the golden values of analysis-methods.md."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from scipy import stats
from statsmodels.stats.contingency_tables import Table
from statsmodels.stats.inter_rater import cohens_kappa
from statsmodels.stats.inter_rater import fleiss_kappa as sm_fleiss
from statsmodels.stats.proportion import proportion_confint

from analysis import agreement, channels, context, integration, preference, recognition
from analysis.confusion import confusion_table
from analysis.exclusions import apply_exclusions

LEVELS = ["neutral", "happy", "sad", "angry"]
INCONSISTENT = {("happy", "angry"), ("sad", "angry"), ("angry", "neutral")}


@pytest.fixture
def fc(tutor_study) -> pd.DataFrame:
    kept, _ = apply_exclusions(tutor_study.answers, [])
    return kept.loc[kept["kind"] == "forced_choice"]


@pytest.fixture
def congruent_counts(consistent_counts) -> np.ndarray:
    return np.stack([consistent_counts[i, i] for i in range(4)])


def random_answers(rng: np.random.Generator, n_participants: int = 12) -> pd.DataFrame:
    rows = [
        (f"p{p}", s, a, v, rng.choice(LEVELS))
        for p in range(n_participants)
        for s in ("s1", "s2", "s3")
        for a in LEVELS
        for v in LEVELS
    ]
    return pd.DataFrame(rows, columns=["participant", "situation", "audio", "visual", "response"])


def test_confusion_matches_crosstab():
    df = random_answers(np.random.default_rng(3))
    cm = confusion_table(df, labels=LEVELS, audio_levels=LEVELS, visual_levels=LEVELS)
    cross = pd.crosstab([df["audio"], df["visual"]], df["response"])
    for row in cm.itertuples():
        assert row.count == cross.loc[(row.audio, row.visual), row.response]
    assert (cm.groupby(["audio", "visual"])["percent"].sum().round(9) == 100).all()


def test_congruent_recognition_golden_values(congruent_counts):
    rates = recognition.unbiased_hit_rates(congruent_counts)
    assert rates["H"] == pytest.approx([0.867, 0.867, 0.700, 0.933], abs=5e-4)
    assert rates["Hu"] == pytest.approx([0.727, 0.805, 0.639, 0.688], abs=5e-4)
    assert rates["pc"] == pytest.approx([0.0646, 0.0583, 0.0479, 0.0792], abs=5e-5)
    table = recognition.agreement_table(congruent_counts).set_index("measure")["value"]
    assert table["overall accuracy P"] == pytest.approx(0.842, abs=5e-4)
    assert table["Cohen's kappa"] == pytest.approx(0.789, abs=5e-4)
    assert table["Cohen's kappa"] == pytest.approx(cohens_kappa(congruent_counts).kappa)
    assert table["Rosenthal-Rubin pi"] == pytest.approx(0.941, abs=5e-4)
    assert table["m-alternative d'"] == pytest.approx(2.095, abs=5e-4)
    assert recognition.one_vs_rest_dprime(congruent_counts) == pytest.approx(
        [2.61, 2.98, 2.43, 2.60], abs=5e-3
    )


def test_mafc_dprime_reference_points():
    assert recognition.mafc_dprime(0.80, 4) == pytest.approx(1.893, abs=5e-4)
    for p in (0.6, 0.75, 0.9):
        assert recognition.mafc_dprime(p, 2) == pytest.approx(
            np.sqrt(2) * stats.norm.ppf(p), abs=1e-6
        )


def test_hu_test_per_participant_matches_scipy(fc):
    by_p = recognition.recognition_by_participant(fc, labels=LEVELS)
    pooled = np.zeros((4, 4))
    cong = fc.loc[fc["audio"].astype(str) == fc["visual"].astype(str)]
    for a, r in zip(cong["audio"].astype(str), cong["response"], strict=True):
        pooled[LEVELS.index(a), LEVELS.index(r)] += 1
    table = recognition.recognition_table(by_p, pooled, LEVELS).set_index("emotion")
    for emotion in LEVELS:
        part = cong.loc[cong["audio"].astype(str) == emotion]
        hu, pc = [], []
        for _pid, mine in cong.groupby("participant"):
            hits = ((mine["audio"].astype(str) == emotion) & (mine["response"] == emotion)).sum()
            stimuli = (mine["audio"].astype(str) == emotion).sum()
            uses = (mine["response"] == emotion).sum()
            hu.append(hits**2 / (stimuli * uses) if uses else 0.0)
            pc.append(stimuli * uses / len(mine) ** 2)
        expected = stats.ttest_rel(np.arcsin(np.sqrt(hu)), np.arcsin(np.sqrt(pc)))
        assert table.loc[emotion, "t"] == pytest.approx(expected.statistic)
        assert table.loc[emotion, "p"] == pytest.approx(expected.pvalue)
        assert table.loc[emotion, "n"] == len(part)
    raw = table["p"].to_numpy()
    order = np.argsort(raw)
    holm = np.maximum.accumulate(np.minimum(1, raw[order] * (4 - np.arange(4))))
    assert table["p_holm"].to_numpy()[order] == pytest.approx(holm)


def test_context_tests_match_scipy_and_statsmodels():
    rng = np.random.default_rng(5)
    df = random_answers(rng)
    counts = context.context_counts(df, context="situation", labels=LEVELS)
    table = counts.pivot(index="context", columns="response", values="count")[LEVELS]
    res = context.context_tests(counts, n_resamples=999, rng=np.random.default_rng(1))
    res = res.set_index("test")
    pearson = stats.chi2_contingency(table.to_numpy(), correction=False)
    assert res.loc["Pearson chi-square", "statistic"] == pytest.approx(pearson.statistic)
    assert res.loc["Pearson chi-square", "p"] == pytest.approx(pearson.pvalue)
    expected = pearson.expected_freq
    obs = table.to_numpy()
    g = 2 * np.sum(obs * np.log(obs / expected))
    assert res.loc["G-test (likelihood ratio)", "statistic"] == pytest.approx(g)
    assert context.g_statistic(obs) == pytest.approx(g)
    v = np.sqrt(pearson.statistic / (obs.sum() * (min(obs.shape) - 1)))
    assert res.loc["Cramer's V", "statistic"] == pytest.approx(v)
    assert 0 < res.loc["Monte Carlo chi-square", "p"] <= 1
    resid = Table(obs).standardized_resids
    mine = counts.pivot(index="context", columns="response", values="adjusted_residual")[
        LEVELS
    ].to_numpy()
    assert mine == pytest.approx(np.asarray(resid))


def _naive_permutation_p(df, observed, n, rng):
    table_of = lambda ctx: pd.crosstab(ctx, df["response"]).to_numpy()  # noqa: E731
    hits = 0
    groups = df.groupby(["participant", "audio", "visual"]).indices.values()
    values = df["situation"].to_numpy()
    for _ in range(n):
        shuffled = values.copy()
        for idx in groups:
            shuffled[idx] = rng.permutation(values[idx])
        hits += context.g_statistic(table_of(shuffled)) >= observed - 1e-9
    return (1 + hits) / (n + 1)


def test_stratified_permutation_agrees_with_row_by_row_shuffle():
    rng = np.random.default_rng(11)
    df = random_answers(rng, n_participants=6)
    # A context effect: in s2 half the answers become angry.
    s2 = (df["situation"] == "s2") & (rng.random(len(df)) < 0.3)
    df.loc[s2, "response"] = "angry"
    res = context.stratified_permutation_g(
        df,
        context="situation",
        strata=["participant", "audio", "visual"],
        labels=LEVELS,
        n_permutations=1999,
        rng=np.random.default_rng(2),
    )
    observed = res.loc[0, "statistic"]
    assert observed == pytest.approx(
        context.g_statistic(pd.crosstab(df["situation"], df["response"]).to_numpy())
    )
    naive = _naive_permutation_p(df, observed, 400, np.random.default_rng(3))
    assert res.loc[0, "p"] == pytest.approx(naive, abs=0.04)


def test_stratified_permutation_keeps_strata_of_any_size():
    # Strata of 6 answers use the row-by-row fallback; under no effect p is not small.
    df = random_answers(np.random.default_rng(8), n_participants=4)
    df = pd.concat([df, df.assign(participant=df["participant"] + "b")], ignore_index=True)
    res = context.stratified_permutation_g(
        df,
        context="situation",
        strata=["audio", "visual"],
        labels=LEVELS,
        n_permutations=199,
        rng=np.random.default_rng(0),
    )
    assert 0.005 < res.loc[0, "p"] <= 1


def test_sign_flip_matches_scipy_exact_permutation():
    x = np.array([0.33, 0.67, -0.33, 1.0, 0.0, 0.33, 0.67, 0.33, -0.33, 0.67])
    p, method = channels.sign_flip_test(x, rng=np.random.default_rng(0))
    ref = stats.permutation_test(
        (x,), np.mean, permutation_type="samples", n_resamples=np.inf, alternative="two-sided"
    )
    assert method == "exact (2^10)"
    assert p == pytest.approx(ref.pvalue)


def test_channel_following_golden_values(fc):
    consistent = [
        (a, v) not in INCONSISTENT
        for a, v in zip(fc["audio"].astype(str), fc["visual"].astype(str), strict=True)
    ]
    inc = channels.incongruent_answers(fc.loc[consistent], audio="audio", visual="visual")
    assert inc["follow_visual"].mean() == pytest.approx(0.556, abs=5e-4)
    assert inc["follow_audio"].mean() == pytest.approx(0.278, abs=5e-4)
    assert inc["follow_neither"].mean() == pytest.approx(0.167, abs=5e-4)


def test_following_table_rows_and_gee(fc):
    inc = channels.incongruent_answers(fc, audio="audio", visual="visual")
    by_p = channels.following_by_participant(inc)
    table = channels.following_table(
        inc, by_p, n_resamples=99, n_bootstrap=199, rng=np.random.default_rng(0)
    )
    pairs = table.loc[table["row"] == "pair"]
    assert len(pairs) == 12 and (pairs["participants"] == 10).all()
    angry_sad = pairs.loc[(pairs["audio"] == "angry") & (pairs["visual"] == "sad")].iloc[0]
    assert angry_sad["pA"] == pytest.approx(19 / 30)
    gee = table.loc[table["row"] == "GEE model"].iloc[0]
    pooled = table.loc[table["row"] == "all incongruent"].iloc[0]
    # Equal cluster sizes: the intercept-only GEE estimate is the pooled mean score.
    assert gee["D"] == pytest.approx(inc["score"].mean())
    assert gee["D"] == pytest.approx(pooled["D"])
    assert gee["D_t_low"] < gee["D"] < gee["D_t_high"]
    model = channels.following_gee(
        inc, participant="participant", audio="audio", visual="visual", context="situation"
    )
    assert model["term"].iloc[0] == "Intercept"
    assert np.isfinite(model["se"]).all()


def test_fleiss_kappa_matches_statsmodels_and_golden(consistent_counts):
    rng = np.random.default_rng(4)
    table = rng.multinomial(10, [0.4, 0.3, 0.2, 0.1], size=20)
    assert agreement.fleiss_kappa(table) == pytest.approx(sm_fleiss(table, method="fleiss"))
    items = consistent_counts.reshape(16, 4)
    items = items[items.sum(axis=1) > 0]
    assert len(items) == 13
    assert agreement.fleiss_kappa(items) == pytest.approx(0.385, abs=5e-4)


def test_integration_models_golden_values(consistent_counts):
    models = integration.model_table(consistent_counts).set_index("model")
    assert models.loc["FLMP (main-effects logit)", "neg_loglik"] == pytest.approx(315.5, abs=0.05)
    assert models.loc["FLMP (main-effects logit)", "RMSD"] == pytest.approx(0.037, abs=5e-4)
    assert models.loc["WTAV (weighted averaging)", "neg_loglik"] == pytest.approx(310.5, abs=0.05)
    assert models.loc["WTAV (weighted averaging)", "RMSD"] == pytest.approx(0.057, abs=5e-4)
    assert models.loc["saturated (audio x visual)", "neg_loglik"] == pytest.approx(301.0, abs=0.05)


def test_flmp_matches_statsmodels_mnlogit():
    rng = np.random.default_rng(9)
    rows = []
    for a in LEVELS:
        for v in LEVELS:
            p = np.exp(0.8 * (np.array(LEVELS) == a) + 1.0 * (np.array(LEVELS) == v))
            rows += [(a, v, r) for r in rng.choice(LEVELS, size=120, p=p / p.sum())]
    df = pd.DataFrame(rows, columns=["audio", "visual", "response"])
    counts = integration.cell_counts(
        df,
        audio="audio",
        visual="visual",
        response="response",
        audio_levels=LEVELS,
        visual_levels=LEVELS,
        labels=LEVELS,
    )
    assert (counts > 0).all()
    fit = integration.fit_flmp(counts)
    y = pd.Categorical(df["response"], categories=LEVELS).codes
    reference = smf.mnlogit("y ~ C(audio) + C(visual)", df.assign(y=y)).fit(disp=False)
    assert integration.log_likelihood(counts, fit.probabilities) == pytest.approx(
        reference.llf, abs=1e-4
    )
    assert fit.parameters == reference.params.size
    tests = integration.lr_tests(integration.model_table(counts)).set_index("restricted")
    saturated = smf.mnlogit("y ~ C(audio) * C(visual)", df.assign(y=y)).fit(disp=False)
    assert tests.loc["FLMP (main-effects logit)", "LR"] == pytest.approx(
        2 * (saturated.llf - reference.llf), abs=1e-3
    )


def test_preference_tests_match_published_golden_values():
    df = pd.DataFrame(
        {
            "pair": ["happy"] * 10 + ["angry"] * 10 + ["sad"] * 10,
            "chosen_condition": (
                ["bimodal"] * 2
                + ["unimodal"] * 8
                + ["bimodal"] * 9
                + ["unimodal"]
                + ["bimodal"] * 5
                + ["unimodal"] * 5
            ),
        }
    )
    pref = preference.preference_table(
        df, conditions=["bimodal", "unimodal"], pairs=["happy", "angry", "sad"]
    )
    bi = pref.loc[pref["condition"] == "bimodal"].set_index("pair")
    assert bi["p"].round(3).tolist() == [0.109, 0.021, 1.0]
    assert bi["p_holm"].round(3).tolist() == [0.219, 0.064, 1.0]
    for pair, k in (("happy", 2), ("angry", 9), ("sad", 5)):
        low, high = proportion_confint(k, 10, method="wilson")
        assert bi.loc[pair, "ci_low"] == pytest.approx(100 * low)
        assert bi.loc[pair, "ci_high"] == pytest.approx(100 * high)
        low, high = proportion_confint(k, 10, method="beta")
        assert bi.loc[pair, "ci_exact_low"] == pytest.approx(100 * low)
    assert bi["ci_low"].round(0).tolist() == [6, 60, 24]
    assert bi["ci_high"].round(0).tolist() == [51, 98, 76]


def test_position_rate_and_listener_sign_test(tutor_study):
    pw = tutor_study.answers.loc[tutor_study.answers["kind"] == "pairwise"]
    position = preference.position_table(pw).set_index("pair")
    picked = (pw["chosen"] == pw["first"]).sum()
    assert position.loc["all pairs", "chose_first"] == picked
    assert position.loc["all pairs", "p"] == pytest.approx(stats.binomtest(picked, 30).pvalue)
    listeners = preference.listener_preference(pw, target="bimodal").iloc[0]
    assert listeners["listeners"] == 10
    assert listeners["mean_percent"] == pytest.approx(100 * 16 / 30)
    model = preference.order_model(pw, target="bimodal")
    assert model["estimate"].notna().all()


def test_monte_carlo_sign_flip_and_bootstrap_match_scipy():
    rng = np.random.default_rng(0)
    x = rng.choice(
        [-1, -2 / 3, -1 / 3, 0, 1 / 3, 2 / 3, 1], size=40, p=[0.1, 0.1, 0.15, 0.2, 0.15, 0.15, 0.15]
    )
    p, method = channels.sign_flip_test(x, n_resamples=20000, rng=np.random.default_rng(1))
    assert method == "Monte Carlo (20000)"
    ref = stats.permutation_test(
        (x,), np.mean, permutation_type="samples", n_resamples=20000, alternative="two-sided", rng=2
    )
    assert p == pytest.approx(ref.pvalue, abs=0.015)
    score = rng.choice([-1, 0, 1], size=120)
    inc = pd.DataFrame(
        {
            "participant": np.repeat(np.arange(40), 3),
            "audio": "happy",
            "visual": "sad",
            "follow_visual": (score == 1).astype(int),
            "follow_audio": (score == -1).astype(int),
            "follow_neither": (score == 0).astype(int),
            "score": score,
        }
    )
    by_p = pd.DataFrame(
        {
            "audio": "happy",
            "visual": "sad",
            "participant": np.arange(40),
            "n": 3,
            "pV": 0.0,
            "pA": 0.0,
            "pO": 1.0,
            "D": x,
        }
    )
    row = channels.following_table(
        inc, by_p, n_resamples=999, n_bootstrap=20000, rng=np.random.default_rng(3)
    ).iloc[0]
    ci = stats.bootstrap(
        (x,), np.mean, n_resamples=20000, method="percentile", rng=4
    ).confidence_interval
    assert row["D_boot_low"] == pytest.approx(ci.low, abs=0.02)
    assert row["D_boot_high"] == pytest.approx(ci.high, abs=0.02)
