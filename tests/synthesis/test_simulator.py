"""The corpus simulator: FACS-based ground truth, plausible sentences, files on disk."""

import json

import numpy as np
import pytest

from synthesis.expressions import (
    ACTION_UNITS,
    EMOTION_ACTION_UNITS,
    EMOTIONS,
    GUM_SHOW_UPPER_LIP_RAISE,
    expression_offsets,
)
from synthesis.fap import FAP_NAMES, lip_aperture
from synthesis.labels import read_labels
from synthesis.simulator import simulate_phones, true_model, write_corpus
from synthesis.visemes import viseme_of


def _offset(emotion: str, name: str) -> float:
    return float(expression_offsets(emotion)[FAP_NAMES.index(name)])


def test_emotions_use_the_facs_prototypes() -> None:
    assert EMOTION_ACTION_UNITS["happy"] == (6, 12)
    assert EMOTION_ACTION_UNITS["sad"] == (1, 4, 15)
    assert EMOTION_ACTION_UNITS["angry"] == (4, 5, 7, 23)
    assert EMOTION_ACTION_UNITS["surprise"] == (1, 2, 5, 26)
    assert EMOTION_ACTION_UNITS["fear"] == (1, 2, 4, 5, 20, 26)
    assert EMOTION_ACTION_UNITS["disgust"] == (9, 15, 16)
    assert set(ACTION_UNITS) == {u for units in EMOTION_ACTION_UNITS.values() for u in units}


def test_expressions_read_as_their_emotions() -> None:
    assert _offset("happy", "raise_l_cornerlip") > 100 and _offset("happy", "lift_l_cheek") > 100
    assert _offset("sad", "raise_l_cornerlip") < -100 and _offset("sad", "raise_l_i_eyebrow") > 0
    assert _offset("angry", "squeeze_l_eyebrow") > 100 and _offset("angry", "raise_l_i_eyebrow") < 0
    assert _offset("surprise", "raise_l_o_eyebrow") > 100 and _offset("surprise", "open_jaw") > 0
    assert _offset("surprise", "close_t_l_eyelid") < 0  # eyes wide open
    assert _offset("fear", "stretch_l_cornerlip") > 100 and _offset("fear", "squeeze_l_eyebrow") > 0
    assert _offset("disgust", "raise_nose") > 100 and _offset("disgust", "raise_b_midlip") < 0
    assert not np.any(expression_offsets("neutral"))


def test_happy_and_sad_are_strong_enough_to_read_at_a_glance() -> None:
    """The perception test asks for these emotions: a clear smile, a clearly sad face."""
    for side in ("l", "r"):
        assert _offset("happy", f"raise_{side}_cornerlip") >= 250  # >= 11 px up on the head
        assert _offset("happy", f"lift_{side}_cheek") >= 200  # AU6, the Duchenne cheeks
        assert _offset("sad", f"raise_{side}_i_eyebrow") >= 180  # AU1 wins over AU4's lowering
        assert _offset("sad", f"raise_{side}_o_eyebrow") <= 0  # outer brows not raised
        assert 0 < _offset("sad", f"squeeze_{side}_eyebrow") < 100  # a slight squeeze only
        assert _offset("sad", f"close_t_{side}_eyelid") >= 250  # drooping upper lids
        assert _offset("sad", f"raise_{side}_cornerlip") <= -180  # AU15, corners down
    # Sad's slant is not anger's frown: anger's inner brows go down and squeeze hard.
    assert _offset("angry", "raise_l_i_eyebrow") < 0 < _offset("sad", "raise_l_i_eyebrow")
    assert _offset("sad", "squeeze_l_eyebrow") < 0.5 * _offset("angry", "squeeze_l_eyebrow")


def test_happy_keeps_the_upper_lip_low() -> None:
    """No gums: the smile's upper-lip raise stays small on every frame of happy speech."""
    rng = np.random.default_rng(3)
    model = true_model("happy")
    for _ in range(5):
        tracks = model.predict(simulate_phones(rng))
        assert np.max(-tracks.track("lower_t_midlip")) < 0.6 * GUM_SHOW_UPPER_LIP_RAISE
    assert -_offset("happy", "lower_t_midlip") <= 0.4 * GUM_SHOW_UPPER_LIP_RAISE


@pytest.mark.parametrize("emotion", EMOTIONS)
def test_true_lips_close_at_bilabials(emotion: str) -> None:
    rng = np.random.default_rng(11)
    phones = simulate_phones(rng, words=(6, 8))
    tracks = true_model(emotion).predict(phones, fps=200.0)
    aperture = lip_aperture(tracks)
    bilabials = [p for p in phones if viseme_of(p.symbol) == "PP"]
    assert bilabials
    for phone in bilabials:
        inside = (tracks.times >= phone.start) & (tracks.times <= phone.end)
        assert (aperture[inside] <= 0.05 * aperture.max()).sum() / 200.0 >= 0.03, phone


def test_sentences_are_monotonic_with_pauses_at_the_ends() -> None:
    phones = simulate_phones(np.random.default_rng(0))
    assert phones[0].symbol == "_" and phones[-1].symbol == "_"
    assert all(
        a.end == pytest.approx(b.start, abs=1e-3) for a, b in zip(phones, phones[1:], strict=False)
    )
    assert all(0.03 < p.duration < 0.4 for p in phones)


def test_same_seed_same_corpus(tmp_path) -> None:
    a = write_corpus(tmp_path / "a", emotions=("sad",), sentences=2, test_sentences=1, seed=5)
    b = write_corpus(tmp_path / "b", emotions=("sad",), sentences=2, test_sentences=1, seed=5)
    assert (tmp_path / "a/sad/sad_001.tsv").read_text() == (
        tmp_path / "b/sad/sad_001.tsv"
    ).read_text()
    manifest = json.loads(a.read_text())
    assert manifest["simulated"] is True and "not real motion capture" in manifest["description"]
    assert [r["split"] for r in manifest["recordings"]] == ["train", "test"]
    assert read_labels(tmp_path / "a" / manifest["recordings"][0]["labels"])[0].symbol == "_"
    assert json.loads(b.read_text())["recordings"] == manifest["recordings"]
