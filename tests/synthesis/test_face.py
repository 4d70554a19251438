"""The living face: intensity and ramps, accents, blinks at phrase ends, head and eyes, jaw."""

from __future__ import annotations

import numpy as np
import pytest

from synthesis.espeak import speak
from synthesis.face import MOTION_NAMES, FaceSettings, phrase_boundaries
from synthesis.prosody import prosody_for
from synthesis.tracks import utterance_track
from synthesis.visemes import viseme_of

TEXT = "Nej, du gör samma fel igen. Det heter Linköping."
DEGREE = np.pi / 180 * 1e5


@pytest.fixture(scope="module")
def utterance():
    return speak(TEXT, prosody=prosody_for("happy"))


def test_intensity_scales_the_expression_between_the_neutral_face_and_the_full_one(
    utterance,
) -> None:
    faces = {
        level: utterance_track(utterance, emotion="happy", face=FaceSettings(intensity=level))
        for level in (0.0, 0.5, 1.0)
    }
    neutral = utterance_track(utterance, emotion="neutral")
    times = faces[1.0].tracks.times
    apex = (times > 0.5) & (times < utterance.duration - 0.6)
    corner = {k: f.tracks.track("raise_l_cornerlip")[apex] for k, f in faces.items()}
    np.testing.assert_allclose(corner[0.0], neutral.tracks.track("raise_l_cornerlip")[apex])
    np.testing.assert_allclose(corner[0.5], (corner[0.0] + corner[1.0]) / 2, atol=1e-6)
    assert corner[1.0].mean() > corner[0.0].mean() + 200  # the smile (AU12)
    cheek = {k: f.tracks.track("lift_l_cheek")[apex].mean() for k, f in faces.items()}
    assert cheek[1.0] > cheek[0.5] > cheek[0.0] + 50  # AU6 goes with it
    with pytest.raises(ValueError, match="intensity=1.5"):
        FaceSettings(intensity=1.5)


def test_the_expression_rises_at_the_start_and_relaxes_to_the_listening_pose(utterance) -> None:
    face = utterance_track(utterance, emotion="happy", face=FaceSettings(relax_to=0.5))
    corner = face.tracks.track("raise_l_cornerlip")
    neutral = utterance_track(utterance, emotion="neutral").tracks.track("raise_l_cornerlip")
    assert corner[0] == pytest.approx(neutral[0], abs=1)  # onset: starts from neutral
    assert corner[int(0.5 * 60)] > neutral[int(0.5 * 60)] + 200  # apex within 0.3 s
    names = list(face.tracks.names)
    listening = dict(zip(names, face.listening, strict=True))
    rest = dict(zip(names, utterance_track(utterance, emotion="neutral").listening, strict=True))
    assert listening["open_jaw"] == rest["open_jaw"] == 20  # mouth at rest while listening
    assert rest["raise_l_cornerlip"] < listening["raise_l_cornerlip"] < corner.max()
    document = face.document()
    assert document["listening"]["relax_s"] == 1.5
    assert len(document["listening"]["frame"]) == len(document["names"])
    assert document["face"]["relax_to"] == 0.5


def test_the_upper_face_moves_with_the_speech(utterance) -> None:
    face = utterance_track(utterance, emotion="neutral", face=FaceSettings(blinks=False))
    brow = face.tracks.track("raise_l_i_eyebrow")
    assert len(face.accents) >= 2
    assert brow.std() > 15  # was under 4 units: a frozen upper face
    for t, _ in face.accents:
        k = int(round(t * 60))
        assert brow[k] > np.median(brow) + 30, t  # a brow raise at each pitch accent
    pitch = face.tracks.track("head_pitch")
    assert np.abs(face.tracks.values[:, -len(MOTION_NAMES) :]).max() < 4 * DEGREE
    assert pitch.std() > 0.2 * DEGREE  # nods
    assert np.abs(face.tracks.track("yaw_l_eyeball")).max() > 0.3 * DEGREE  # gaze shifts


def test_blinks_fall_on_phrase_boundaries_and_are_seeded(utterance) -> None:
    boundaries = phrase_boundaries(utterance.phones)
    assert len(boundaries) >= 2  # after "Nej," / "igen." and at the end
    hits = 0
    for seed in range(20):
        lid = utterance_track(utterance, emotion="neutral", seed=seed).tracks
        shut = lid.times[lid.track("close_t_l_eyelid") > 1000]
        hits += sum(any(0 <= s - b < 0.3 for s in shut) for b in boundaries[:-1])
    assert hits >= 0.6 * 20 * len(boundaries[:-1])
    a = utterance_track(utterance, emotion="neutral", seed=4).tracks.values
    b = utterance_track(utterance, emotion="neutral", seed=4).tracks.values
    np.testing.assert_array_equal(a, b)


def test_the_face_is_slightly_asymmetric(utterance) -> None:
    face = utterance_track(utterance, emotion="happy")
    left, right = (face.tracks.track(f"raise_{s}_cornerlip") for s in "lr")
    ratio = left.mean() / right.mean()
    assert 1.04 < ratio < 1.15


def test_the_jaw_opens_in_the_range_measured_for_open_vowels() -> None:
    utterance = speak("Mamma och pappa bor i Linköping.", prosody=prosody_for("neutral"))
    face = utterance_track(utterance, emotion="neutral")
    jaw = face.tracks.track("open_jaw")
    open_vowels = [p for p in face.aligned if viseme_of(p.symbol) in ("a", "aa")]
    peaks = [jaw[int(p.start * 60) : int(p.end * 60) + 1].max() for p in open_vowels]
    millimetres = np.array(peaks) * 30.0 / 1024  # MNS of an adult face, about 30 mm
    # Speech opens the jaw to a half to a quarter of its 40-50 mm maximum.
    assert 10.0 <= millimetres.max() <= 25.0
    assert np.median(millimetres) >= 7.0  # short /a/ between bilabials open less


def test_the_prototypes_get_the_action_units_the_models_lack(utterance) -> None:
    def face(emotion: str, intensity: float = 1.0):
        return utterance_track(utterance, emotion=emotion, face=FaceSettings(intensity=intensity))

    times = face("neutral").tracks.times
    apex = (times > 0.5) & (times < utterance.duration - 0.6)
    chin = {e: face(e).tracks.track("depress_chin")[apex].mean() for e in ("neutral", "sad")}
    assert chin["neutral"] == 0 and chin["sad"] == pytest.approx(220, abs=1)  # AU17
    half = face("sad", 0.5).tracks.track("depress_chin")[apex].mean()
    assert half == pytest.approx(110, abs=1)
    names = list(face("angry").tracks.names)
    listening = dict(zip(names, face("angry").listening, strict=True))
    gap = listening["open_jaw"] - listening["lower_t_midlip"] - listening["raise_b_midlip"]
    assert gap < 0  # AU24: the angry face listens with its lips pressed
