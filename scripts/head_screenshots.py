"""Redraw static/head/screenshots/: the tutor's "Ja, precis!" line in four emotions.

Each emotion speaks with its own voice (eSpeak prosody and voice quality) and face, made as
``synthesis.tutor`` makes the clips (``utterance_track``: acoustic timing, living face).
Poses: ``rest`` the face at rest with its full expression (the listening pose with
``relax_to=1``), ``vowel`` at the centre of the /ɑː/ of "Ja", ``closure`` in the middle of
the acoustic closure of the /p/ of "precis", ``half`` the vowel pose at 50 % intensity.
Frames are rasterised from the serialised SVG (``HeadPage.frame_png``), 400 x 480.

    .venv/bin/python scripts/head_screenshots.py [OUT_DIR] [--sheet SHEET.png]
        [--sentence SENTENCE.png]

``--sheet`` writes the sixteen pictures side by side (rows: emotions; columns: the poses);
``--sentence`` a contact sheet of the happy line every 0.2 s (half size), with the time
over each frame.
"""

from __future__ import annotations

import argparse
import io
import zlib
from pathlib import Path

from synthesis.espeak import speak
from synthesis.face import FaceSettings
from synthesis.prosody import prosody_for
from synthesis.render import HEAD_SIZE, head_page
from synthesis.tracks import SpeechFace, utterance_track
from synthesis.tutor import TUTOR_VOICE
from synthesis.visemes import viseme_of

TEXT = "Ja, precis! Nu sa du Linköping helt rätt."
EMOTIONS = ("neutral", "happy", "sad", "angry")
POSES = ("rest", "vowel", "closure", "half")
OUT = Path(__file__).resolve().parents[1] / "static" / "head" / "screenshots"


def pose_times(face: SpeechFace) -> dict[str, float]:
    """Return the time of each pose (see the module docstring)."""
    vowel = next(p for p in face.aligned if viseme_of(p.symbol) == "aa")
    closure = next(c for c in face.constrictions if c.symbol == "p")
    return {
        "rest": -1.0,  # drawn from the listening pose, not the track
        "vowel": vowel.centre,
        "closure": (closure.onset + closure.release) / 2,
        "half": vowel.centre,
    }


def _faces(emotion: str) -> tuple[SpeechFace, SpeechFace]:
    utterance = speak(TEXT, voice=TUTOR_VOICE, prosody=prosody_for(emotion))
    seed = zlib.crc32(f"tutor_correct_{emotion}_{emotion}".encode())
    full = utterance_track(utterance, emotion=emotion, seed=seed, face=FaceSettings(relax_to=1))
    half = utterance_track(utterance, emotion=emotion, seed=seed, face=FaceSettings(intensity=0.5))
    return full, half


def _sheet(
    pictures: list[list[bytes]],
    path: Path,
    *,
    scale: float = 1.0,
    labels: list[list[str]] | None = None,
) -> None:
    from PIL import Image, ImageDraw

    width, height = (int(round(d * scale)) for d in HEAD_SIZE)
    rows, columns = len(pictures), max(len(r) for r in pictures)
    sheet = Image.new("RGB", (width * columns, height * rows), "white")
    for row, line in enumerate(pictures):
        for column, png in enumerate(line):
            image = Image.open(io.BytesIO(png)).convert("RGB").resize((width, height))
            sheet.paste(image, (column * width, row * height))
            if labels:
                ImageDraw.Draw(sheet).text(
                    (column * width + 6, row * height + 4), labels[row][column], fill="black"
                )
    sheet.save(path)
    print(f"sheet {path}")


def _rows(items: list, width: int = 8) -> list[list]:
    return [items[i : i + width] for i in range(0, len(items), width)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", type=Path, default=OUT)
    parser.add_argument("--sheet", type=Path, default=None)
    parser.add_argument("--sentence", type=Path, default=None)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows: list[list[bytes]] = []
    with head_page() as head:
        for emotion in EMOTIONS:
            full, half = _faces(emotion)
            row = []
            for pose, seconds in pose_times(full).items():
                head.load((half if pose == "half" else full).document())
                if pose == "rest":
                    head.draw_faps(dict(zip(full.tracks.names, full.listening, strict=True)))
                else:
                    head.draw_at(seconds)
                png = head.frame_png(*HEAD_SIZE)
                (args.out / f"{emotion}_{pose}.png").write_bytes(png)
                row.append(png)
                print(f"{emotion}_{pose}.png" + (f" at {seconds:.3f} s" if seconds >= 0 else ""))
            rows.append(row)
            if emotion == "happy" and args.sentence is not None:
                head.load(full.document())
                times = [i * 0.2 for i in range(int(full.tracks.duration / 0.2) + 1)]
                frames = []
                for t in times:
                    head.draw_at(t)
                    frames.append(head.frame_png(*HEAD_SIZE))
                names = [f"{t:.1f} s" for t in times]
                _sheet(_rows(frames), args.sentence, scale=0.5, labels=_rows(names))
    if args.sheet is not None:
        _sheet(rows, args.sheet)


if __name__ == "__main__":
    main()
