"""The analysis reproduces the paper's Table 1 and Table 2 from answers spread over people."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.confusion import confusion_table
from analysis.exclusions import apply_exclusions
from analysis.preference import preference_table

HERE = Path(__file__).resolve().parent


@pytest.fixture
def cm(tutor_study) -> pd.DataFrame:
    kept, _ = apply_exclusions(tutor_study.answers, ["target_not_played_to_end"])
    fc = kept.loc[kept["kind"] == "forced_choice"]
    return confusion_table(fc, labels=["neutral", "happy", "sad", "angry"])


def test_confusion_reproduces_every_count(cm, table1_counts):
    merged = table1_counts.merge(cm, on=["audio", "visual", "response"], suffixes=("_paper", ""))
    assert len(merged) == 64
    assert (merged["count"] == merged["count_paper"]).all()
    assert (merged["n"] == 30).all()


def test_confusion_reproduces_printed_percent_where_consistent(cm, table1_counts, table1_percent):
    merged = table1_percent.merge(table1_counts, on=["audio", "visual", "response"]).merge(
        cm, on=["audio", "visual", "response"]
    )
    consistent = merged.loc[merged["published_consistent"]]
    assert len(consistent) == 52
    assert (np.round(consistent["percent"]) == consistent["published_percent"]).all()
    # Percent is unrounded: 26 of 30 is 86.666..., printed as 87.
    cell = cm.loc[
        (cm["audio"] == "neutral") & (cm["visual"] == "neutral") & (cm["response"] == "neutral")
    ]
    assert cell["percent"].iloc[0] == pytest.approx(100 * 26 / 30)


def test_misprinted_columns_only_sum_to_thirty(cm, table1_counts):
    bad = table1_counts.loc[~table1_counts["published_consistent"], ["audio", "visual"]]
    for audio, visual in bad.drop_duplicates().itertuples(index=False):
        column = cm.loc[(cm["audio"] == audio) & (cm["visual"] == visual)]
        assert column["count"].sum() == 30
        assert column["percent"].sum() == pytest.approx(100)


def test_confusion_by_context_adds_up_to_table1(tutor_study, cm):
    kept, _ = apply_exclusions(tutor_study.answers, [])
    fc = kept.loc[kept["kind"] == "forced_choice"]
    by_ctx = confusion_table(fc, labels=["neutral", "happy", "sad", "angry"], context="situation")
    assert list(by_ctx.columns[:7]) == [
        "context",
        "audio",
        "visual",
        "response",
        "count",
        "n",
        "percent",
    ]
    assert (by_ctx["n"] == 10).all()
    summed = by_ctx.groupby(["audio", "visual", "response"], sort=False)["count"].sum()
    assert summed.to_numpy().tolist() == cm["count"].tolist()


def test_preference_reproduces_table2(tutor_study, table2):
    pw = tutor_study.answers.loc[tutor_study.answers["kind"] == "pairwise"]
    pref = preference_table(pw, conditions=["bimodal", "unimodal"], pairs=["happy", "angry", "sad"])
    assert list(pref.columns[:5]) == ["pair", "condition", "count", "n", "percent"]
    wide = pref.pivot(index="pair", columns="condition", values="percent")
    for row in table2.itertuples():
        assert wide.loc[row.emotion, "bimodal"] == pytest.approx(row.bimodal_percent)
        assert wide.loc[row.emotion, "unimodal"] == pytest.approx(row.unimodal_percent)
    assert (pref["n"] == table2["n_participants"].iloc[0]).all()


def test_committed_fixture_is_what_make_fixture_builds():
    spec = importlib.util.spec_from_file_location("make_fixture", HERE / "make_fixture.py")
    make_fixture = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_fixture)
    answers, participants = make_fixture.paper_study(np.random.default_rng(20261211))
    committed = pd.read_csv(make_fixture.FIXTURE / "answers.csv", dtype=str, keep_default_na=False)
    rebuilt = answers.astype(str).reset_index(drop=True)
    pd.testing.assert_frame_equal(rebuilt, committed, check_dtype=False)
