"""Talking-head clips as files: an utterance's face track (``.track.json``) and voice (``.m4a``).

Used by `avlab make-head-clip` and by the import of a definition whose clip says ``speak``.
"""

from __future__ import annotations

from pathlib import Path

from synthesis.espeak import Utterance


def write_head_clip(
    base: Path,
    utterance: Utterance,
    *,
    emotion: str,
    intensity: float = 1.0,
    seed: int = 0,
    fps: float = 60.0,
    voice_emotion: str | None = None,
) -> tuple[Path, Path]:
    """Write BASE.track.json and BASE.m4a for ``utterance`` with the face in ``emotion``.

    ``intensity`` 0..1 scales the expression (``FaceSettings.intensity``); raises ValueError
    for an emotion without a shipped model.
    """
    from synthesis.face import FaceSettings
    from synthesis.render import encode_audio
    from synthesis.tracks import utterance_track, write_track

    tracks = utterance_track(
        utterance,
        emotion=emotion,
        fps=fps,
        seed=seed,
        face=FaceSettings(intensity=intensity),
        voice_emotion=voice_emotion,
    )
    track_path = write_track(tracks, base.with_name(base.name + ".track.json"))
    audio_path = encode_audio(
        utterance.samples, utterance.sample_rate, base.with_name(base.name + ".m4a")
    )
    return track_path, audio_path


def speak_head_clip(
    base: Path,
    text: str,
    *,
    emotion: str = "neutral",
    intensity: float = 1.0,
    variant: str | None = None,
    seed: int = 0,
    fps: float = 60.0,
) -> tuple[Path, Path]:
    """Speak ``text`` with eSpeak NG in the emotion's prosody and write its head clip."""
    from synthesis.espeak import speak
    from synthesis.prosody import prosody_for

    utterance = speak(text, prosody=prosody_for(emotion), variant=variant)
    return write_head_clip(
        base,
        utterance,
        emotion=emotion,
        intensity=intensity,
        seed=seed,
        fps=fps,
        voice_emotion=emotion,
    )
