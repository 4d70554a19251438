"""The docstring examples hold, every public function is documented, plots return their Axes."""

from __future__ import annotations

import doctest
import importlib
import inspect
import pkgutil

import matplotlib
import numpy as np
import pandas as pd
import pytest

import analysis
from analysis import channels, confusion, context, plots, preference, recognition
from analysis.exclusions import apply_exclusions

MODULES = sorted(m.name for m in pkgutil.walk_packages(analysis.__path__, "analysis."))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_hold(name):
    result = doctest.testmod(
        importlib.import_module(name), optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
    )
    assert result.failed == 0


@pytest.mark.parametrize("name", MODULES)
def test_public_functions_have_docstrings(name):
    module = importlib.import_module(name)
    for attr, value in vars(module).items():
        if attr.startswith("_") or getattr(value, "__module__", None) != name:
            continue
        if inspect.isfunction(value) or inspect.isclass(value):
            assert (value.__doc__ or "").strip(), f"{name}.{attr} has no docstring"


@pytest.fixture
def fc(tutor_study) -> pd.DataFrame:
    kept, _ = apply_exclusions(tutor_study.answers, [])
    return kept.loc[kept["kind"] == "forced_choice"]


def test_plots_draw_on_the_given_axes_or_a_new_one(fc, tutor_study):
    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    labels = ["neutral", "happy", "sad", "angry"]
    cm = confusion.confusion_table(fc, labels=labels)
    inc = channels.incongruent_answers(fc, audio="audio", visual="visual")
    by_p = channels.following_by_participant(inc)
    pw = tutor_study.answers.loc[tutor_study.answers["kind"] == "pairwise"]
    calls = [
        (plots.plot_confusion, (cm,), {}),
        (
            plots.plot_context_bias,
            (context.context_counts(fc, context="situation", labels=labels),),
            {},
        ),
        (
            plots.plot_channel_recognition,
            (confusion.channel_recognition(cm, fixed="audio", level="neutral"),),
            {"title": "t"},
        ),
        (plots.plot_response_distribution, (cm,), {"audio": "happy", "visual": "sad"}),
        (plots.plot_following, (channels.following_intervals(by_p), by_p), {}),
        (plots.plot_hu, (recognition.recognition_by_participant(fc, labels=labels),), {}),
        (plots.plot_preference, (preference.preference_table(pw),), {"condition": "bimodal"}),
    ]
    for plot, args, kwargs in calls:
        ax = Figure().add_subplot()
        assert plot(*args, ax=ax, **kwargs) is ax
        assert ax.patches or ax.lines, plot.__name__
    import matplotlib.pyplot as plt

    ax = plots.plot_confusion(cm)
    assert ax.figure is not None
    plt.close(ax.figure)


def test_emotion_colours_are_fixed_and_distinct():
    colours = plots.emotion_colors(["angry", "neutral", "happy", "sad", "calm", "bored"])
    assert colours["angry"] == plots.emotion_colors(["angry"])["angry"]
    assert len(set(colours.values())) == 6
    assert np.all([c.startswith("#") for c in colours.values()])


def _legend(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def _ticks(ax) -> list[str]:
    return [t.get_text() for t in ax.get_xticklabels()]


def test_figures_4_to_7_are_grouped_and_ordered_as_the_papers(fc, tutor_study, table1_counts):
    """Figure 4: tot-happy, tot-angry, tot-sad with Sit1-hap, Sit2-ang, Sit3-sad; 5/6: the
    varying channel's levels in Table 1's order; 7a/7b: the paper's counts on the bars."""
    from matplotlib.figure import Figure

    from analysis.definition import context_emotions

    labels = ["neutral", "happy", "sad", "angry"]
    ties = context_emotions(
        tutor_study.definition, context="situation", channels=["audio", "visual"], labels=labels
    )
    assert ties == {"correct": "happy", "same_mistake": "angry", "different_mistake": "sad"}
    counts = context.context_counts(fc, context="situation", labels=labels)
    names = {"correct": "1 correct (happy)", "same_mistake": "2 same_mistake (angry)"}
    names["different_mistake"] = "3 different_mistake (sad)"
    ax = plots.plot_context_bias(
        counts,
        responses=context.figure4_responses(labels, ties),
        context_names=names,
        legend_title="situation",
        ax=Figure().add_subplot(),
    )
    assert _ticks(ax) == ["tot-happy", "tot-angry", "tot-sad"]
    assert _legend(ax)[:3] == list(names.values())
    assert ax.get_legend().get_title().get_text() == "situation"
    first_series = [p.get_height() for p in ax.patches[:3]]
    in_correct = counts.loc[counts["context"] == "correct"].set_index("response")["count"]
    assert first_series == [in_correct[r] for r in ("happy", "angry", "sad")]

    cm = confusion.confusion_table(fc, labels=labels)
    for fixed, channel in (("audio", "face"), ("visual", "voice")):
        rec = confusion.channel_recognition(cm, fixed=fixed, level="neutral")
        ax = plots.plot_channel_recognition(rec, title="t", ax=Figure().add_subplot())
        assert _ticks(ax) == [f"{channel} {e}" for e in labels]
        assert _legend(ax) == [*labels, f"matches the {channel}"]

    paper = table1_counts.set_index(["audio", "visual", "response"])["count"]
    for voice, face in (("happy", "sad"), ("sad", "happy")):
        ax = plots.plot_response_distribution(
            cm, audio=voice, visual=face, annotate=True, ax=Figure().add_subplot()
        )
        shown = [t.get_text() for t in ax.texts]
        assert shown == [
            f"{100 * paper[(voice, face, r)] / 30:.0f} % ({paper[(voice, face, r)]})"
            for r in labels
        ]
        assert _ticks(ax)[labels.index(face)].endswith("(face)")
        assert _ticks(ax)[labels.index(voice)].endswith("(voice)")


def test_confusion_figure_of_one_channel_names_only_that_channel(fc):
    from matplotlib.figure import Figure

    labels = ["neutral", "happy", "sad", "angry"]
    cm = confusion.confusion_table(fc, visual="visual", audio=None, labels=labels)
    ax = plots.plot_confusion(cm, ax=Figure().add_subplot())
    assert _legend(ax) == [*labels, "matches face"]
    assert _ticks(ax) == [f"face\n{e}" for e in labels]
    assert not [t.get_text() for t in ax.texts if t.get_text().startswith("voice")]
