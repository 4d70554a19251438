"""Commands for the tutor study's stimuli: `avlab generate-tutor` and `avlab render-video`."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("generate-tutor")
@click.argument("out", type=click.Path(file_okay=False, path_type=Path))
@click.option("--fps", default=60.0, show_default=True, help="Frame rate of the face tracks.")
@click.option(
    "--video",
    type=click.Choice(["mp4", "webm"]),
    default=None,
    help="Also render each tutor clip as a video file (headless Chromium + ffmpeg).",
)
def generate_tutor(out: Path, fps: float, video: str | None) -> None:
    """Build every clip of the tutor study (voices, face tracks, media section) into OUT."""
    from synthesis import tutor

    def report(done: int, total: int, clip_id: str) -> None:
        click.echo(f"[{done:2d}/{total}] {clip_id}")

    written = tutor.generate_tutor(out, progress=report, fps=fps)
    click.echo(f"{len(written)} files in {out}; media section: {out / 'tutor_media.yaml'}")
    if video:
        from synthesis.render import head_page, render_video

        tracks = sorted(out.glob("*.track.json"))
        with head_page() as head:
            for i, track in enumerate(tracks, start=1):
                clip_id = track.name.removesuffix(".track.json")
                target = render_video(
                    track, out / f"{clip_id}.m4a", out / f"{clip_id}.{video}", head=head
                )
                click.echo(f"[{i:2d}/{len(tracks)}] {target.name}")


@click.command("render-video")
@click.argument("track", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.argument("audio", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.argument("out", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--fps", default=30.0, show_default=True, help="Video frame rate.")
@click.option(
    "--scale", default=1.2, show_default=True, help="Frame size as a multiple of 400x480."
)
def render_video(track: Path, audio: Path, out: Path, fps: float, scale: float) -> None:
    """Render a talking-head TRACK with its AUDIO to OUT (.mp4 or .webm), frame by frame."""
    from synthesis import render

    result = render.render_video(track, audio, out, fps=fps, scale=scale)
    click.echo(f"wrote {result}")
