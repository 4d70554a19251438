"""A recorded voice end to end: WAV + TextGrid -> face timed on the audio -> stimulus report.

The "recording" is a stand-in made with eSpeak NG at another rate (130 wpm, the tutor speaks
at 160), written as a WAV file and a Praat TextGrid as an aligner would; the pipeline sees
nothing but those two files.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from synthesis.cli_tutor import check_stimuli, make_head_clip
from synthesis.espeak import speak
from synthesis.labels import write_textgrid
from synthesis.prosody import Prosody
from synthesis.render import encode_audio
from synthesis.stimulus_report import check_stimuli as check


@pytest.mark.parametrize("snr_db", [None, 40.0])
def test_a_recording_with_its_textgrid_drives_the_head_and_passes_the_checks(
    tmp_path: Path, snr_db: float | None
) -> None:
    take = speak("Mamma och pappa bor i Linköping.", prosody=Prosody(pitch=45, rate=130))
    samples = take.samples
    if snr_db is not None:  # a quiet room: white noise 40 dB below the speech
        rms = np.sqrt(np.mean(samples.astype(float) ** 2))
        noise = np.random.default_rng(0).normal(0, rms / 10 ** (snr_db / 20), len(samples))
        samples = np.clip(samples + noise, -32767, 32767).astype(np.int16)
    wav = encode_audio(samples, take.sample_rate, tmp_path / "take.wav")
    grid = tmp_path / "take.TextGrid"
    write_textgrid(take.phones, grid)
    clips = tmp_path / "clips"
    clips.mkdir()
    runner = CliRunner()
    result = runner.invoke(
        make_head_clip,
        [str(clips / "take"), "--recording", str(wav), "--alignment", str(grid)]
        + ["--emotion", "sad", "--intensity", "50"],
    )
    assert result.exit_code == 0, result.output
    document = json.loads((clips / "take.track.json").read_text())
    assert document["face"]["intensity"] == 0.5
    assert [a[0] for a in document["alignment"]] == [p.symbol for p in take.phones]
    assert sum(1 for m in document["landmarks"] if m["viseme"] == "PP") >= 5
    result = runner.invoke(check_stimuli, [str(clips), "--out", str(tmp_path / "report")])
    assert result.exit_code == 0, result.output
    report = check(clips)
    assert len(report.tokens) >= 5 and all(t["strict"] for t in report.tokens)

    # A track without its alignment is checked against the TextGrid beside it.
    del document["alignment"]
    (clips / "take.track.json").write_text(json.dumps(document))
    (clips / "take.TextGrid").write_bytes(grid.read_bytes())
    assert len(check(clips).tokens) == len(report.tokens)
    (clips / "take.TextGrid").unlink()
    assert check(clips).problems == [
        "take.track.json: no phone alignment (neither in the track nor a TextGrid beside it)"
    ]
