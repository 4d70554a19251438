"""Time the speech side of stimulus synthesis: eSpeak NG, face tracks, audio, the tutor set.

    .venv/bin/python bench/bench_speech.py            # speech, tracks, audio, generate-tutor
    .venv/bin/python bench/bench_speech.py --video    # plus offline video rendering

Prints one line per step: the median over repeats, and the real-time factor where it applies
(seconds of work per second of speech; below 1 is faster than real time).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from synthesis.acoustics import find_constrictions
from synthesis.espeak import _synthesise_fresh, speak
from synthesis.prosody import prosody_for
from synthesis.render import encode_audio, render_video
from synthesis.tracks import speech_track, track_to_dict, utterance_track, write_track
from synthesis.tutor import generate_tutor
from synthesis.voice_measures import measure_voice

TEXT = (
    "Nej, du gör samma fel igen. Det heter Linköping, inte Linkköping. Lyssna noga och "
    "försök en gång till, så ska du se att det går bättre."
)


def _median_seconds(step: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        step()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _line(name: str, seconds: float, speech_seconds: float | None = None) -> None:
    rtf = f"  ({seconds / speech_seconds:.4f} x real time)" if speech_seconds else ""
    print(f"{name:<44} {seconds * 1000:9.1f} ms{rtf}")


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--video", action="store_true", help="also time offline video")
    args = parser.parse_args()

    utterance = speak(TEXT, prosody=prosody_for("neutral"))
    seconds = utterance.duration
    print(f"utterance: {seconds:.2f} s of speech, {len(utterance.phones)} phones")

    def fresh_speak(emotion: str) -> object:
        _synthesise_fresh.cache_clear()  # time the real synthesis, not the memo
        return speak(TEXT, prosody=prosody_for(emotion))

    for emotion in ("neutral", "sad"):
        _line(
            f"eSpeak NG synthesis + alignment ({emotion})",
            _median_seconds(lambda e=emotion: fresh_speak(e), args.repeats),
            seconds,
        )
    _line(
        "eSpeak NG, memoised (same input again)",
        _median_seconds(lambda: speak(TEXT, prosody=prosody_for("neutral")), args.repeats),
        seconds,
    )
    _line(
        "acoustic landmarks (stops, /f v m/)",
        _median_seconds(
            lambda: find_constrictions(utterance.samples, utterance.sample_rate, utterance.phones),
            args.repeats,
        ),
        seconds,
    )
    _line(
        "living face track (utterance_track, 60 fps)",
        _median_seconds(lambda: utterance_track(utterance, emotion="happy"), args.repeats),
        seconds,
    )
    _line(
        "voice measures (Praat F0, LUFS, alpha ratio)",
        _median_seconds(
            lambda: measure_voice(utterance.samples, utterance.sample_rate, utterance.phones),
            args.repeats,
        ),
        seconds,
    )
    for fps in (60.0, 100.0):
        _line(
            f"face track, model + blinks ({fps:.0f} fps)",
            _median_seconds(
                lambda f=fps: speech_track(
                    utterance.phones, emotion="happy", duration=seconds, fps=f
                ),
                args.repeats,
            ),
            seconds,
        )
    tracks = speech_track(utterance.phones, emotion="happy", duration=seconds)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        _line(
            "track JSON write",
            _median_seconds(lambda: write_track(tracks, out / "t.json"), args.repeats),
        )
        _line(
            "audio encode to .m4a (ffmpeg)",
            _median_seconds(
                lambda: encode_audio(utterance.samples, utterance.sample_rate, out / "a.m4a"),
                args.repeats,
            ),
            seconds,
        )
        _line(
            "generate-tutor (53 clips, cold)",
            _median_seconds(
                lambda: (_synthesise_fresh.cache_clear(), generate_tutor(out / "tutor")), 1
            ),
        )
        if args.video:
            audio = encode_audio(utterance.samples, utterance.sample_rate, out / "v.m4a")
            start = time.perf_counter()
            render_video(track_to_dict(tracks), audio, out / "clip.mp4", fps=30)
            _line("video render .mp4, 30 fps (incl. browser)", time.perf_counter() - start, seconds)


if __name__ == "__main__":
    main()
