"""Placeholder media for a definition: real WebM clips that say what they stand for.

Until talking-head stimuli are generated (``avlab generate-tutor``), the demo and the browser
tests play these: a coloured picture per visual level with the clip's id written on it, and a
tone per audio level. They are real VP9/Opus files, so the whole media path (import, content
store, range requests, playback logging) is exercised.
"""

from __future__ import annotations

import io
import subprocess
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import imageio_ffmpeg
from ruamel.yaml import YAML

from analysis.plots import KNOWN_EMOTIONS
from avlab_core.definition import Definition, load_definition

# The analysis's colour-blind-safe colour per emotion, so a placeholder looks like its bars.
LEVEL_COLOURS = {
    level: "0x" + colour.lstrip("#")
    for level, colour in {
        **KNOWN_EMOTIONS,
        "surprise": "#66CCEE",
        "fear": "#228833",
        "disgust": "#AA3377",
    }.items()
}
LEVEL_TONES = {
    "neutral": 220,
    "happy": 330,
    "sad": 196,
    "angry": 262,
    "surprise": 392,
    "fear": 294,
    "disgust": 175,
}


def _levels_in(clip_id: str, levels: list[str]) -> list[str]:
    # In clip-id order: for tutor_<situation>_<audio>_<visual>, the last is the visual level.
    return [part for part in clip_id.split("_") if part in levels]


def placeholder_command(
    clip_id: str, out: Path, *, seconds: float, colour: str, tone: int, text: bool = True
) -> list[str]:
    """Return the ffmpeg command that writes one placeholder clip."""
    video = f"color=c={colour}:s=320x240:r=30:d={seconds}"
    if text:
        label = clip_id.replace("_", " ")
        video += (
            f",drawtext=text='{label}':fontcolor=white:fontsize=18:box=1:"
            "boxcolor=black@0.5:x=(w-text_w)/2:y=(h-text_h)/2"
        )
    audio = f"sine=f={tone}:d={seconds},volume=0.2"
    return [
        imageio_ffmpeg.get_ffmpeg_exe(),
        "-hide_banner",
        "-loglevel",
        "error",
        "-y",
        "-f",
        "lavfi",
        "-i",
        video,
        "-f",
        "lavfi",
        "-i",
        audio,
        "-shortest",
        "-c:v",
        "libvpx-vp9",
        "-deadline",
        "realtime",
        "-cpu-used",
        "8",
        "-b:v",
        "200k",
        "-pix_fmt",
        "yuv420p",
        "-c:a",
        "libopus",
        "-b:a",
        "48k",
        str(out),
    ]


def make_placeholder_media(
    definition: Definition,
    base_dir: Path,
    *,
    context_seconds: float = 1.5,
    target_seconds: float = 2.0,
    progress: Callable[[str], None] | None = None,
) -> list[Path]:
    """Write a placeholder file for every clip of the definition that is missing under base_dir.

    Clips used as a trial's target get ``target_seconds``, the others ``context_seconds``.
    Only video clips are generated (a definition naming audio-only or talking-head clips needs
    real files). Returns the files written.
    """
    levels = sorted({lv for f in definition.spec.factors.values() for lv in f.levels})
    targets = {t.target for ts in definition.trials.values() for t in ts if t.target}
    targets |= {s.target for ts in definition.trials.values() for t in ts for s in t.stimuli}
    jobs = []
    for clip in definition.clips.values():
        if not clip.video or clip.audio or clip.track:
            continue
        out = (base_dir / clip.video).resolve()
        if out.exists():
            continue
        out.parent.mkdir(parents=True, exist_ok=True)
        found = _levels_in(clip.id, levels)
        colour = LEVEL_COLOURS.get(found[-1] if found else "", "0x333333")
        tone = LEVEL_TONES.get(found[-2] if len(found) > 1 else (found[0] if found else ""), 247)
        seconds = target_seconds if clip.id in targets else context_seconds
        jobs.append((clip.id, out, seconds, colour, tone))

    def run(job: tuple[str, Path, float, str, int]) -> Path:
        clip_id, out, seconds, colour, tone = job
        cmd = placeholder_command(clip_id, out, seconds=seconds, colour=colour, tone=tone)
        if subprocess.run(cmd, capture_output=True, check=False).returncode != 0:
            # No usable font on this machine: the colour and tone still tell the levels.
            cmd = placeholder_command(
                clip_id, out, seconds=seconds, colour=colour, tone=tone, text=False
            )
            subprocess.run(cmd, capture_output=True, check=True)
        if progress:
            progress(f"made {out.name}")
        return out

    with ThreadPoolExecutor(max_workers=2) as pool:
        return list(pool.map(run, jobs))


def with_placeholder_media(text: str) -> str:
    """Return a definition text whose ``media`` are placeholder videos, blocks unchanged.

    For running a study's design before its stimuli exist, and for browser tests that must not
    spend minutes on real speech: each clip becomes ``{video: media/<clip id>.webm}``.
    """
    definition = load_definition(text)
    yaml = YAML(typ="rt", pure=True)
    data = yaml.load(text)
    data["media"] = {
        cid: {"video": f"media/{cid}.webm"}
        for cid, clip in definition.clips.items()
        if not clip.generated  # the hearing check's sounds are avlab's own, kept as they are
    }
    out = io.StringIO()
    yaml.dump(data, out)
    return out.getvalue()


def without_block(text: str, block_id: str) -> str:
    """Return a definition text with one block removed (everything else as written).

    For runs that exercise the rest of a study without one of its blocks: the load benchmark
    and the API tests leave the tutor's hearing check out (simulated participants cannot hear).
    """
    import io

    from ruamel.yaml import YAML

    yaml = YAML(typ="rt", pure=True)
    data = yaml.load(text)
    data["blocks"] = [b for b in data["blocks"] if b["id"] != block_id]
    out = io.StringIO()
    yaml.dump(data, out)
    return out.getvalue()
