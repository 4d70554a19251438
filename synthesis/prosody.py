"""Per-emotion voice settings for eSpeak NG: pitch level, pitch range, rate and volume.

eSpeak NG has no emotional voices, so an emotion is approximated the way rule-based emotional
synthesis has done since Murray & Arnott (1993): happy is higher, wider and a little faster;
sad is lower, flatter, slower and softer; angry is louder and faster with a wide range; fear
is high and fast; disgust is low and slow. The numbers are eSpeak NG's own parameter scales.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Prosody:
    """eSpeak NG speech parameters; the defaults are eSpeak NG's own.

    ``pitch`` and ``pitch_range`` are on eSpeak's 0..100 scale (50 = the voice's own base pitch
    and range); ``rate`` is in words per minute (80..450); ``volume`` in percent (0..200);
    ``word_gap`` is extra silence between words in units of 10 ms.
    """

    pitch: int = 50
    pitch_range: int = 50
    rate: int = 175
    volume: int = 100
    word_gap: int = 0

    def __post_init__(self) -> None:
        checks = {
            "pitch": (self.pitch, 0, 100),
            "pitch_range": (self.pitch_range, 0, 100),
            "rate": (self.rate, 80, 450),
            "volume": (self.volume, 0, 200),
            "word_gap": (self.word_gap, 0, 100),
        }
        for name, (value, low, high) in checks.items():
            if not low <= value <= high:
                raise ValueError(f"Prosody.{name}={value} is outside eSpeak's {low}..{high}")


# The neutral rate is a little below eSpeak's 175 wpm because a tutor speaks deliberately.
EMOTION_PROSODY: dict[str, Prosody] = {
    "neutral": Prosody(pitch=50, pitch_range=50, rate=160, volume=100),
    "happy": Prosody(pitch=68, pitch_range=85, rate=175, volume=115),
    "sad": Prosody(pitch=35, pitch_range=15, rate=125, volume=75),
    "angry": Prosody(pitch=42, pitch_range=80, rate=180, volume=150),
    "surprise": Prosody(pitch=72, pitch_range=95, rate=170, volume=120),
    "fear": Prosody(pitch=75, pitch_range=30, rate=195, volume=95),
    "disgust": Prosody(pitch=38, pitch_range=40, rate=130, volume=100),
}


def prosody_for(emotion: str) -> Prosody:
    """Return the eSpeak settings for an emotion; raise ValueError naming unknown ones."""
    try:
        return EMOTION_PROSODY[emotion]
    except KeyError:
        known = ", ".join(EMOTION_PROSODY)
        raise ValueError(f"no prosody for emotion {emotion!r}; known: {known}") from None
