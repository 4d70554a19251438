"""Redraw static/head/screenshots/: the tutor's "Ja, precis!" line in four emotions.

Each emotion speaks with its own voice (eSpeak prosody) and face (shipped model + blinks, as
``synthesis.tutor`` makes the clips); ``rest`` is drawn at 0 s, ``vowel`` at the centre of the
first long open vowel (the /ɑː/ of "Ja"), ``closure`` at the centre of the /p/ of "precis".
Frames are rasterised from the serialised SVG (``HeadPage.frame_png``), 400 x 480.

    .venv/bin/python scripts/head_screenshots.py [OUT_DIR] [--sheet SHEET.png]

``--sheet`` also writes all twelve pictures side by side (rows: emotions; columns: rest,
vowel, closure) for comparing them at a glance.
"""

from __future__ import annotations

import argparse
import io
import zlib
from pathlib import Path

from synthesis.espeak import speak
from synthesis.prosody import prosody_for
from synthesis.render import HEAD_SIZE, head_page
from synthesis.tracks import speech_track, track_to_dict
from synthesis.tutor import TUTOR_VOICE
from synthesis.visemes import viseme_of

TEXT = "Ja, precis! Nu sa du Linköping helt rätt."
EMOTIONS = ("neutral", "happy", "sad", "angry")
POSES = ("rest", "vowel", "closure")
OUT = Path(__file__).resolve().parents[1] / "static" / "head" / "screenshots"


def pose_times(phones: list) -> dict[str, float]:
    """Return the time of each pose: 0 s, the first /ɑː/ centre, the first /p/ centre."""
    vowel = next(p for p in phones if viseme_of(p.symbol) == "aa")
    closure = next(p for p in phones if p.symbol == "p")
    return {"rest": 0.0, "vowel": vowel.centre, "closure": closure.centre}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", type=Path, default=OUT)
    parser.add_argument("--sheet", type=Path, default=None)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    pictures: dict[tuple[str, str], bytes] = {}
    with head_page() as head:
        for emotion in EMOTIONS:
            utterance = speak(TEXT, voice=TUTOR_VOICE, prosody=prosody_for(emotion))
            clip_id = f"tutor_correct_{emotion}_{emotion}"
            tracks = speech_track(
                utterance.phones,
                emotion=emotion,
                duration=utterance.duration,
                seed=zlib.crc32(clip_id.encode()),
            )
            head.load(track_to_dict(tracks))
            for pose, seconds in pose_times(utterance.phones).items():
                head.draw_at(seconds)
                png = head.frame_png(*HEAD_SIZE)
                (args.out / f"{emotion}_{pose}.png").write_bytes(png)
                pictures[emotion, pose] = png
                print(f"{emotion}_{pose}.png at {seconds:.3f} s")
    if args.sheet is not None:
        from PIL import Image

        width, height = HEAD_SIZE
        sheet = Image.new("RGB", (width * len(POSES), height * len(EMOTIONS)), "white")
        for row, emotion in enumerate(EMOTIONS):
            for column, pose in enumerate(POSES):
                image = Image.open(io.BytesIO(pictures[emotion, pose]))
                sheet.paste(image.convert("RGB"), (column * width, row * height))
        sheet.save(args.sheet)
        print(f"sheet {args.sheet}")


if __name__ == "__main__":
    main()
