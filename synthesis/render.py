"""Media files through the imageio-ffmpeg ffmpeg: audio in and out, and offline head videos.

A video is made by drawing the same browser head (``static/js/talking_head.js``) frame by frame
in headless Chromium through Playwright: each frame is drawn at exactly ``i / fps`` with
``head.drawAt`` and captured as a PNG, so the output does not depend on the machine's speed;
ffmpeg then encodes the frames and muxes the clip's audio. One drawing code path serves the
participant's browser and the exported file.
"""

from __future__ import annotations

import base64
import json
import mimetypes
import subprocess
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

STATIC_DIR = Path(__file__).resolve().parent.parent / "static"
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)
# Pages are served from this never-resolving origin by Playwright's request routing: no port,
# no network, and ES modules load as they would from the avlab server.
_ORIGIN = "http://avlab-head.invalid"
HEAD_SIZE = (400, 480)  # the head's viewBox; video frames are a multiple of it

_VIDEO_CODECS = {
    ".mp4": [
        "-c:v",
        "libx264",
        "-preset",
        "medium",
        "-crf",
        "20",
        "-pix_fmt",
        "yuv420p",
        "-c:a",
        "aac",
        "-b:a",
        "128k",
        "-movflags",
        "+faststart",
    ],
    ".webm": [
        "-c:v",
        "libvpx-vp9",
        "-b:v",
        "0",
        "-crf",
        "32",
        "-pix_fmt",
        "yuv420p",
        "-c:a",
        "libopus",
        "-b:a",
        "96k",
    ],
}
_AUDIO_CODECS = {
    ".m4a": ["-c:a", "aac", "-b:a", "96k", "-movflags", "+faststart"],
    ".wav": ["-c:a", "pcm_s16le"],
    ".ogg": ["-c:a", "libopus", "-b:a", "64k"],
    ".opus": ["-c:a", "libopus", "-b:a", "64k"],
}


def ffmpeg_exe() -> str:
    """Return the path of the ffmpeg binary shipped by the imageio-ffmpeg wheel."""
    import imageio_ffmpeg

    return imageio_ffmpeg.get_ffmpeg_exe()


def _run_ffmpeg(args: list[str], stdin: bytes | None = None) -> bytes:
    command = [ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-nostdin", *args]
    if stdin is not None:
        command.remove("-nostdin")
    result = subprocess.run(command, input=stdin, capture_output=True, check=False)
    if result.returncode != 0:
        message = result.stderr.decode("utf-8", "replace").strip()
        raise RuntimeError(f"ffmpeg failed ({result.returncode}): {message}")
    return result.stdout


def encode_audio(samples: np.ndarray, sample_rate: int, path: str | Path) -> Path:
    """Write mono int16 samples as .m4a (AAC), .wav, .ogg or .opus, chosen by the extension."""
    path = Path(path)
    codec = _AUDIO_CODECS.get(path.suffix.lower())
    if codec is None:
        raise ValueError(
            f"unsupported audio extension {path.suffix!r}: use {sorted(_AUDIO_CODECS)}"
        )
    pcm = np.ascontiguousarray(samples, dtype="<i2").tobytes()
    _run_ffmpeg(
        [
            "-f",
            "s16le",
            "-ar",
            str(sample_rate),
            "-ac",
            "1",
            "-i",
            "pipe:0",
            *codec,
            "-y",
            str(path),
        ],
        stdin=pcm,
    )
    return path


def decode_audio(path: str | Path, *, sample_rate: int = 22050) -> np.ndarray:
    """Read any audio (or a video's audio) as mono int16 samples at ``sample_rate``."""
    raw = _run_ffmpeg(
        ["-i", str(path), "-vn", "-ac", "1", "-ar", str(sample_rate), "-f", "s16le", "pipe:1"]
    )
    return np.frombuffer(raw, dtype="<i2").copy()


def _route_static(route: Any) -> None:
    from urllib.parse import urlsplit

    relative = urlsplit(route.request.url).path.lstrip("/")
    file = (STATIC_DIR.parent / relative).resolve()
    if STATIC_DIR not in file.parents or not file.is_file():
        route.fulfill(status=404, body="not found")
        return
    content_type = mimetypes.guess_type(file.name)[0] or "application/octet-stream"
    if file.suffix == ".js":
        content_type = "text/javascript"
    route.fulfill(status=200, body=file.read_bytes(), content_type=content_type)


_RASTERISE_JS = """async ([width, height]) => {
    const svg = window.avlabHead.svg.cloneNode(true);
    svg.setAttribute('width', width);
    svg.setAttribute('height', height);
    const image = new Image();
    image.src = 'data:image/svg+xml;charset=utf-8,' +
        encodeURIComponent(new XMLSerializer().serializeToString(svg));
    await image.decode();
    const canvas = document.createElement('canvas');
    canvas.width = width;
    canvas.height = height;
    canvas.getContext('2d').drawImage(image, 0, 0, width, height);
    return canvas.toDataURL('image/png');
}"""


class HeadPage:
    """The head's preview page open in render mode, drawn and captured on request."""

    def __init__(self, page: Any) -> None:
        self.page = page

    def load(self, track: dict[str, Any]) -> None:
        """Load an ``avlab-fap-track`` object into the head."""
        self.page.evaluate("(t) => { window.avlabHead.load(t); }", track)

    def draw_at(self, seconds: float) -> dict[str, Any]:
        """Draw the loaded track at ``seconds`` and return the head's geometry."""
        return self.page.evaluate("(s) => window.avlabHead.drawAt(s)", seconds)

    def draw_faps(self, faps: dict[str, float]) -> dict[str, Any]:
        """Draw an explicit pose of FAP values and return the head's geometry."""
        return self.page.evaluate("(f) => window.avlabHead.drawFaps(f)", faps)

    def frame_png(self, width: int, height: int) -> bytes:
        """Rasterise the head's SVG afresh into a width x height PNG.

        Screenshots of the live page are not repeatable: Chromium re-rasters only what changed
        since the last frame, and the edges then depend on the frames before. Drawing the
        serialised SVG into a new canvas gives the same pixels for the same pose every time.
        """
        data_url = self.page.evaluate(_RASTERISE_JS, [width, height])
        return base64.b64decode(data_url.split(",", 1)[1])

    def screenshot(self, path: str | Path | None = None) -> bytes:
        """Capture the viewport (the face alone) as PNG bytes, also written to ``path``."""
        return self.page.screenshot(path=None if path is None else str(path), type="png")


@contextmanager
def head_page(*, scale: float = 1.0) -> Iterator[HeadPage]:
    """Open the head in headless Chromium, sized ``scale`` x 400 x 480 CSS px."""
    from playwright.sync_api import sync_playwright

    width, height = (round(side * scale) for side in HEAD_SIZE)
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS))
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            page.route(f"{_ORIGIN}/**", _route_static)
            page.goto(f"{_ORIGIN}/static/head/index.html?render=1")
            page.wait_for_function("() => window.avlabHead !== undefined")
            yield HeadPage(page)
        finally:
            browser.close()


def render_video(
    track: dict[str, Any] | str | Path,
    audio: str | Path | None,
    out: str | Path,
    *,
    fps: float = 30.0,
    scale: float = 1.2,
    head: HeadPage | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Render a head track (object or JSON file) to .mp4 (H.264/AAC) or .webm (VP9/Opus).

    Frames are drawn at exact times i / fps, so the result is the same on any machine; the
    video lasts as long as the track, and the audio, if given, is cut or padded to match.
    Pass an open ``head`` (from ``head_page``) to render many clips in one browser.
    """
    out = Path(out)
    codec = _VIDEO_CODECS.get(out.suffix.lower())
    if codec is None:
        raise ValueError(f"unsupported video extension {out.suffix!r}: use .mp4 or .webm")
    if not isinstance(track, dict):
        track = json.loads(Path(track).read_text(encoding="utf-8"))
    if head is None:
        with head_page() as page:
            return render_video(
                track, audio, out, fps=fps, scale=scale, head=page, progress=progress
            )
    # Even sizes: H.264 and VP9 subsample the colour planes by two.
    width, height = (2 * round(side * scale / 2) for side in HEAD_SIZE)
    duration = (len(track["frames"]) - 1) / float(track["fps"])
    n_frames = int(np.floor(duration * fps + 1e-9)) + 1
    frames = bytearray()
    head.load(track)
    for i in range(n_frames):
        head.draw_at(i / fps)
        frames += head.frame_png(width, height)
        if progress:
            progress(i + 1, n_frames)
    video_in = ["-f", "image2pipe", "-framerate", str(fps), "-c:v", "png", "-i", "pipe:0"]
    audio_in = ["-i", str(audio)] if audio else []
    # apad + -t: the audio is padded with silence or cut, so the file ends with the face.
    audio_filter = ["-af", "apad"] if audio else ["-an"]
    length = ["-t", f"{n_frames / fps:.6f}"]
    _run_ffmpeg(
        [*video_in, *audio_in, *audio_filter, *codec, *length, "-y", str(out)],
        stdin=bytes(frames),
    )
    return out
