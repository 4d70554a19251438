"""The articulation model: phones -> FAP tracks, its file format, the shipped models."""

import json

import numpy as np
import pytest

from synthesis.expressions import EMOTIONS, GUM_SHOW_UPPER_LIP_RAISE
from synthesis.fap import FAP_NAMES, lip_aperture
from synthesis.model import ArticulationModel, load_shipped, shipped_emotions, viseme_sequence
from synthesis.phones import Phone


def _phones(spec: str, step: float = 0.09) -> list[Phone]:
    """Return phones of equal length from space-separated eSpeak mnemonics."""
    return [Phone(s, i * step, (i + 1) * step) for i, s in enumerate(spec.split())]


SENTENCE = _phones("_: m 'a m a p 'i: b u: _:")


def test_predict_covers_zero_to_the_last_end() -> None:
    tracks = load_shipped("neutral").predict(SENTENCE, fps=60.0)
    assert tracks.names == FAP_NAMES
    assert tracks.values.shape == (int(round(SENTENCE[-1].end * 60)) + 1, len(FAP_NAMES))
    assert tracks.emotion == "neutral"
    longer = load_shipped("neutral").predict(SENTENCE, fps=30.0, duration=2.0)
    assert longer.values.shape[0] == 61


def test_shipped_models_cover_the_contract_emotions() -> None:
    assert {"neutral", "happy", "sad", "angry"} <= set(shipped_emotions())
    with pytest.raises(ValueError, match="no shipped model"):
        load_shipped("bored")


def test_save_load_round_trip(tmp_path) -> None:
    model = load_shipped("sad")
    path = tmp_path / "sad.json"
    model.save(path)
    again = ArticulationModel.load(path)
    np.testing.assert_allclose(
        again.predict(SENTENCE).values, model.predict(SENTENCE).values, rtol=1e-5, atol=1e-3
    )
    data = json.loads(path.read_text())
    assert data["format"] == "avlab-articulation-model" and data["emotion"] == "sad"
    assert data["viseme_table"]["espeak"]["p"] == "PP"


def test_load_rejects_other_files(tmp_path) -> None:
    path = tmp_path / "x.json"
    path.write_text(json.dumps({"format": "something-else", "version": 1}))
    with pytest.raises(ValueError, match="avlab-articulation-model"):
        ArticulationModel.load(path)


def test_diphthong_becomes_two_segments() -> None:
    seq = viseme_sequence([Phone("AY1", 0.0, 0.2)])
    np.testing.assert_allclose(seq.centre, [0.05, 0.15])


@pytest.mark.parametrize("emotion", [e for e in EMOTIONS])
def test_lips_close_at_every_bilabial_for_30_ms(emotion: str) -> None:
    """S3: at /p b m/ the lip opening falls to <= 5 % of the utterance's maximum for >= 30 ms."""
    fps = 200.0
    tracks = load_shipped(emotion).predict(SENTENCE, fps=fps)
    aperture = lip_aperture(tracks)
    for phone in SENTENCE:
        if phone.symbol in ("m", "p", "b"):
            inside = (tracks.times >= phone.start) & (tracks.times <= phone.end)
            closed = aperture[inside] <= 0.05 * aperture.max()
            assert closed.sum() / fps >= 0.030, (emotion, phone)


def test_happy_face_does_not_show_the_gums() -> None:
    tracks = load_shipped("happy").predict(SENTENCE)
    assert np.max(-tracks.track("lower_t_midlip")) < GUM_SHOW_UPPER_LIP_RAISE
    assert np.min(tracks.track("raise_l_cornerlip")) > 100  # and it does smile


def test_rounding_is_anticipated_across_a_consonant() -> None:
    """In "i: k u:" the lips start protruding during /k/, before the rounded vowel."""
    tracks = load_shipped("neutral").predict(_phones("_: i: k u: _:", 0.12), fps=100.0)
    push = tracks.track("push_t_lip")
    t = tracks.times
    at_i, at_k, at_u = (push[np.argmin(np.abs(t - c))] for c in (0.18, 0.30, 0.42))
    assert at_i < at_k < at_u
    assert at_k > at_i + 0.3 * (at_u - at_i)
