"""eSpeak NG through ctypes: audio, phone alignment from phoneme events, prosody and voices."""

from __future__ import annotations

import numpy as np
import pytest

from synthesis.espeak import EMOTION_PROSODY, Prosody, phones_from_events, speak
from synthesis.prosody import prosody_for

SENTENCE = "Nej, du gör samma fel igen. Det heter Linköping."


def _median_f0(samples: np.ndarray, sample_rate: int) -> float:
    """Estimate the median pitch of voiced 40 ms frames by autocorrelation (60-400 Hz)."""
    frame = int(0.04 * sample_rate)
    x = samples.astype(float)
    loud = np.percentile(np.abs(x), 90) * 0.3
    estimates = []
    for start in range(0, len(x) - frame, frame):
        chunk = x[start : start + frame]
        if np.abs(chunk).mean() < loud:
            continue
        chunk = chunk - chunk.mean()
        ac = np.correlate(chunk, chunk, "full")[frame - 1 :]
        low, high = int(sample_rate / 400), int(sample_rate / 60)
        lag = low + int(np.argmax(ac[low:high]))
        if ac[lag] > 0.3 * ac[0]:
            estimates.append(sample_rate / lag)
    return float(np.median(estimates))


@pytest.mark.parametrize("emotion", sorted(EMOTION_PROSODY))
def test_alignment_is_monotonic_and_ends_at_the_audio_duration(emotion: str) -> None:
    utterance = speak(SENTENCE, prosody=EMOTION_PROSODY[emotion])
    phones = utterance.phones
    assert phones[0].start == 0.0
    assert phones[-1].end == pytest.approx(utterance.duration, abs=1e-9)
    assert all(p.end > p.start for p in phones)
    assert all(a.end == b.start for a, b in zip(phones, phones[1:], strict=False))
    starts = np.array([p.start for p in phones])
    assert np.all(np.diff(starts) > 0)
    assert utterance.samples.dtype == np.int16
    assert utterance.sample_rate == 22050


def test_phone_symbols_are_clean_espeak_mnemonics() -> None:
    symbols = [p.symbol for p in speak("Jag bor i Linköping.").phones]
    assert symbols[:3] == ["j", "A:", "g"]
    # The word's soft k is eSpeak's tj-sound "S;"; stress marks ("'", ",") are stripped.
    assert ["l", "I", "N", "S;", "Y:", "p", "I", "N"] == symbols[8:16]
    assert not any(s[0] in "',%" for s in symbols)


def test_phoneme_code_gives_the_mispronounced_hard_k() -> None:
    symbols = [p.symbol for p in speak("Jag bor i [[l'INkY:p,IN]].").phones]
    assert "k" in symbols
    assert "S;" not in symbols


def test_phones_from_events_drops_language_switches_stress_and_empty_phones() -> None:
    events = [(0.05, "(en)"), (0.05, "l"), (0.10, "'I"), (0.10, ",N"), (0.20, "_:")]
    phones = phones_from_events(events, duration=0.30)
    assert [(p.symbol, p.start, p.end) for p in phones] == [
        ("_", 0.0, 0.05),
        ("l", 0.05, 0.10),
        ("N", 0.10, 0.20),
        ("_:", 0.20, 0.30),
    ]


def test_phones_from_events_clamps_late_events_and_handles_no_events() -> None:
    assert [p.symbol for p in phones_from_events([], duration=0.2)] == ["_"]
    phones = phones_from_events([(0.0, "a"), (0.5, "b")], duration=0.3)
    assert [(p.symbol, p.end) for p in phones] == [("a", 0.3)]


def test_sad_is_slower_and_softer_than_angry() -> None:
    sad = speak(SENTENCE, prosody=prosody_for("sad"))
    angry = speak(SENTENCE, prosody=prosody_for("angry"))
    assert sad.duration > 1.3 * angry.duration
    rms = [np.sqrt(np.mean(u.samples.astype(float) ** 2)) for u in (sad, angry)]
    assert rms[1] > 1.5 * rms[0]


def test_happy_is_higher_than_sad_and_the_female_variant_higher_than_the_default() -> None:
    happy = speak(SENTENCE, prosody=prosody_for("happy"))
    sad = speak(SENTENCE, prosody=prosody_for("sad"))
    assert _median_f0(happy.samples, 22050) > 1.2 * _median_f0(sad.samples, 22050)
    male = speak(SENTENCE)
    female = speak(SENTENCE, variant="f3")
    assert _median_f0(female.samples, 22050) > 1.4 * _median_f0(male.samples, 22050)
    assert female.voice == "sv+f3"


def test_errors_name_what_is_wrong() -> None:
    with pytest.raises(ValueError, match="no voice 'xx'"):
        speak("hej", voice="xx")
    with pytest.raises(ValueError, match="empty"):
        speak("   ")
    with pytest.raises(ValueError, match="rate=20"):
        Prosody(rate=20)
    with pytest.raises(ValueError, match="no prosody for emotion 'bored'"):
        prosody_for("bored")


def test_the_same_input_gives_the_same_audio_and_alignment_whatever_came_before() -> None:
    import synthesis.espeak

    first = speak(SENTENCE, prosody=prosody_for("angry"))
    for text in ("Hej då!", "Ja, precis!", SENTENCE):
        synthesis.espeak._synthesise_fresh.cache_clear()  # a real synthesis each time
        speak(text, prosody=prosody_for("happy"))
        again = speak(SENTENCE, prosody=prosody_for("angry"))
        assert again.samples.tobytes() == first.samples.tobytes()
        assert again.phones == first.phones


def test_no_emotion_clips_and_loudness_matching_removes_the_level_cue() -> None:
    from synthesis.voice import loudness_lufs, match_loudness, peak_dbfs

    levels = {}
    for emotion in ("neutral", "happy", "sad", "angry"):
        utterance = speak(SENTENCE, prosody=prosody_for(emotion))
        assert peak_dbfs(utterance.samples) <= -1.0 + 1e-3, emotion
        levels[emotion] = loudness_lufs(utterance.samples, 22050)
        matched = match_loudness(utterance.samples, 22050, -26.0)
        assert loudness_lufs(matched, 22050) == pytest.approx(-26.0, abs=0.1)
    assert max(levels, key=levels.get) == "angry" and min(levels, key=levels.get) == "sad"
    with pytest.raises(ValueError, match="outside -60..-5"):
        match_loudness(utterance.samples, 22050, 3.0)


def test_the_tilt_moves_high_frequency_energy_by_its_gain() -> None:
    from synthesis.voice import high_shelf

    rng = np.random.default_rng(0)
    noise = rng.normal(0, 1000, 22050)
    tilted = high_shelf(noise, 22050, 6.0)
    spectrum = lambda x: np.abs(np.fft.rfft(x)) ** 2  # noqa: E731
    freqs = np.fft.rfftfreq(len(noise), 1 / 22050)
    high = freqs > 4000
    low = freqs < 200
    gain_high = 10 * np.log10(spectrum(tilted)[high].sum() / spectrum(noise)[high].sum())
    gain_low = 10 * np.log10(spectrum(tilted)[low].sum() / spectrum(noise)[low].sum())
    assert gain_high == pytest.approx(6.0, abs=0.5)
    assert gain_low == pytest.approx(0.0, abs=0.5)
