"""The hearing check's stimuli, measured on the WAV files avlab writes, and its pass rule."""

from __future__ import annotations

import io
import wave

import numpy as np
import pytest

from avlab_core import hearing


def decoded(test: str, seed: int) -> tuple[np.ndarray, hearing.Stimulus]:
    """Render a trial, write it as WAV, read the file back: the samples a browser plays."""
    stimulus = hearing.render(test, seed)
    with wave.open(io.BytesIO(hearing.wav_bytes(stimulus.samples))) as w:
        assert (w.getnchannels(), w.getsampwidth(), w.getframerate()) == (2, 2, 22050)
        pcm = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2").reshape(-1, 2)
    return pcm.astype(float) / 32767, stimulus


def interval(samples: np.ndarray, stimulus: hearing.Stimulus, n: int) -> np.ndarray:
    start, end = stimulus.intervals[n - 1]
    return samples[start:end]


def band_phase(part: np.ndarray, low: float, high: float) -> float:
    """Return the interaural phase difference (radians) over a frequency band, power-weighted."""
    left, right = (np.fft.rfft(part[:, c]) for c in (0, 1))
    freqs = np.fft.rfftfreq(len(part), 1 / hearing.SAMPLE_RATE)
    band = (freqs >= low) & (freqs <= high)
    return float(np.angle(np.sum(left[band] * np.conj(right[band]))))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_huggins_target_shifts_the_600_hz_band_by_pi_in_one_ear_only(seed):
    samples, stimulus = decoded("huggins", seed)
    target = interval(samples, stimulus, stimulus.answer)
    centre, half = hearing.HUGGINS_CENTRE_HZ, hearing.HUGGINS_HALF_WIDTH
    inside = band_phase(target, centre * (1 - 0.8 * half), centre * (1 + 0.8 * half))
    assert abs(abs(inside) - np.pi) < 0.05, inside
    below = band_phase(target, 100, centre * (1 - 2 * half))
    above = band_phase(target, centre * (1 + 2 * half), 5000)
    assert abs(below) < 0.05 and abs(above) < 0.05, (below, above)
    for n in range(1, 4):
        if n != stimulus.answer:
            foil = interval(samples, stimulus, n)
            assert np.array_equal(foil[:, 0], foil[:, 1]), "the other intervals are diotic"
    # Silence between the intervals, and every interval at the same level.
    gap = samples[stimulus.intervals[0][1] : stimulus.intervals[1][0]]
    assert not gap.any()
    peaks = [np.abs(interval(samples, stimulus, n)).max() for n in range(1, 4)]
    assert max(peaks) == pytest.approx(hearing.LEVEL, abs=1e-3)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_antiphase_trial_has_one_softer_tone_and_one_antiphase_tone(seed):
    samples, stimulus = decoded("antiphase", seed)
    rms = [np.sqrt(np.mean(interval(samples, stimulus, n) ** 2)) for n in range(1, 4)]
    softer = stimulus.answer
    others = [n for n in range(1, 4) if n != softer]
    for n in others:
        assert 20 * np.log10(rms[softer - 1] / rms[n - 1]) == pytest.approx(-6.0, abs=0.05)
    antiphase = [
        n
        for n in others
        if np.allclose(
            interval(samples, stimulus, n)[:, 1], -interval(samples, stimulus, n)[:, 0], atol=1e-4
        )
    ]
    in_phase = [
        n
        for n in range(1, 4)
        if np.array_equal(
            interval(samples, stimulus, n)[:, 0], interval(samples, stimulus, n)[:, 1]
        )
    ]
    assert len(antiphase) == 1 and sorted(in_phase + antiphase) == [1, 2, 3]
    assert softer in in_phase
    # Summed as loudspeakers in a room would (left + right), the antiphase tone all but vanishes.
    mixed = [np.abs(interval(samples, stimulus, n).sum(axis=1)).max() for n in range(1, 4)]
    assert mixed[antiphase[0] - 1] < 0.01 * mixed[softer - 1]
    part = interval(samples, stimulus, softer)[:, 0]
    freqs = np.fft.rfftfreq(len(part), 1 / hearing.SAMPLE_RATE)
    assert freqs[np.argmax(np.abs(np.fft.rfft(part)))] == pytest.approx(200, abs=1)


def test_stimuli_are_seeded_and_answers_known_without_rendering():
    assert hearing.wav_bytes(hearing.render("huggins", 7).samples) == hearing.wav_bytes(
        hearing.render("huggins", 7).samples
    )
    answers = set()
    for seed in range(30):
        for test in hearing.TESTS:
            assert hearing.answer_of(seed) == hearing.render(test, seed).answer
        answers.add(hearing.answer_of(seed))
    assert answers == {1, 2, 3}
    seeds = {
        hearing.trial_seed(0, a, t, i) for a in (1, 2) for t in hearing.TESTS for i in range(6)
    }
    assert len(seeds) == 24
    with pytest.raises(ValueError, match="unknown headphone test 'beep'"):
        hearing.render("beep", 1)


def test_pass_rule_is_the_published_five_of_six():
    assert hearing.passed(5, pass_score=5) and hearing.passed(6, pass_score=5)
    assert not hearing.passed(4, pass_score=5)
