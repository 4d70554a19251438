"""Importing definitions: media checked and stored, mistakes refused, nothing half-stored."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import imageio_ffmpeg
import pytest
import sqlalchemy as sa

from app.extensions import db
from app.media import MediaStore
from app.models import ClipRecord, Experiment, MediaFile
from app.services.accounts import create_user
from app.services.experiments import ImportRefused, import_experiment
from avlab_core.definition import DefinitionError

MINIMAL = """\
slug: mini
title: Mini
consent: Yes.
media:
  face: {video: face.webm, audio: voice.wav}
  voice: {audio: voice.wav}
blocks:
  - id: b
    kind: forced_choice
    choices: [{id: x, label: X, key: "1"}, {id: y, label: Y, key: "2"}]
    trials:
      - {id: t1, target: face}
      - {id: t2, target: voice}
"""


def _ffmpeg(*args: str) -> None:
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-loglevel", "error", "-y", *args], check=True)


@pytest.fixture
def mini_dir(tmp_path: Path) -> Path:
    folder = tmp_path / "mini"
    folder.mkdir()
    _ffmpeg(
        "-f",
        "lavfi",
        "-i",
        "testsrc=s=160x120:d=0.5:r=25",
        "-c:v",
        "libvpx-vp9",
        "-deadline",
        "realtime",
        "-cpu-used",
        "8",
        str(folder / "face.webm"),
    )
    _ffmpeg("-f", "lavfi", "-i", "sine=f=440:d=0.5", str(folder / "voice.wav"))
    (folder / "experiment.yaml").write_text(MINIMAL, encoding="utf-8")
    return folder


def _store(app) -> MediaStore:
    return MediaStore(Path(app.config["MEDIA_FOLDER"]))


def test_video_and_audio_are_muxed_into_one_file(app, owner, mini_dir):
    result = import_experiment(
        db.session, mini_dir / "experiment.yaml", owner=owner, store=_store(app)
    )
    clips = {c.clip_id: c for c in result.experiment.clips}
    assert clips["face"].clip_type == "video" and clips["voice"].clip_type == "audio"
    muxed = clips["face"].media
    assert muxed.mime_type == "video/webm" and muxed.extension == "webm"
    path = _store(app).path_for(muxed.sha256, muxed.extension)
    probe = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
        capture_output=True,
        text=True,
    ).stderr
    assert "Video: vp9" in probe and "Audio: opus" in probe
    assert clips["voice"].media.mime_type == "audio/wav"
    assert abs(muxed.duration_s - 0.5) < 0.1


def test_missing_media_file_is_refused_and_nothing_is_stored(app, owner, mini_dir):
    (mini_dir / "voice.wav").unlink()
    with pytest.raises(DefinitionError) as info:
        import_experiment(db.session, mini_dir / "experiment.yaml", owner=owner, store=_store(app))
    assert "media.face" in str(info.value) and "voice.wav" in str(info.value)
    assert db.session.scalar(sa.select(sa.func.count()).select_from(Experiment)) == 0
    assert db.session.scalar(sa.select(sa.func.count()).select_from(MediaFile)) == 0


def test_a_file_that_is_not_media_is_refused(app, owner, mini_dir):
    (mini_dir / "voice.wav").write_text("not audio at all")
    with pytest.raises(DefinitionError) as info:
        import_experiment(db.session, mini_dir / "experiment.yaml", owner=owner, store=_store(app))
    assert "voice.wav: not a recognised media file" in str(info.value)
    assert db.session.scalar(sa.select(sa.func.count()).select_from(Experiment)) == 0


def test_wrong_kind_of_file_for_the_clip_is_refused(app, owner, mini_dir):
    shutil.copy(mini_dir / "face.webm", mini_dir / "voice.wav")  # a video named .wav
    text = MINIMAL.replace("  face: {video: face.webm, audio: voice.wav}\n", "")
    text = text.replace("      - {id: t1, target: face}\n", "")
    (mini_dir / "experiment.yaml").write_text(text, encoding="utf-8")
    with pytest.raises(DefinitionError) as info:
        import_experiment(db.session, mini_dir / "experiment.yaml", owner=owner, store=_store(app))
    assert "expected audio but the file is video/webm" in str(info.value)


def test_reimport_allowed_until_someone_starts(app, owner, tutor, tutor_dir, participants):
    again = import_experiment(
        db.session, tutor_dir / "experiment.yaml", owner=owner, store=_store(app)
    )
    assert not again.created and again.experiment.id == tutor.id
    assert db.session.scalar(sa.select(sa.func.count()).select_from(ClipRecord)) == 53
    participants.started(tutor)
    before = tutor.definition_sha256
    with pytest.raises(ImportRefused, match="already has 1 participant"):
        import_experiment(db.session, tutor_dir / "experiment.yaml", owner=owner, store=_store(app))
    db.session.rollback()
    assert db.session.get(Experiment, tutor.id).definition_sha256 == before


def test_another_experimenter_cannot_replace_an_experiment(app, tutor, tutor_dir):
    other = create_user(db.session, "someone-else", "another password")
    with pytest.raises(ImportRefused, match="belongs to another experimenter"):
        import_experiment(db.session, tutor_dir / "experiment.yaml", owner=other, store=_store(app))


def test_impossible_order_constraints_are_refused_at_import(app, owner, mini_dir):
    text = MINIMAL.replace("blocks:", "factors:\n  f: {levels: [x, y]}\nblocks:")
    text = text.replace(
        "      - {id: t1, target: face}\n      - {id: t2, target: voice}\n",
        "".join(
            f"      - {{id: t{i}, levels: {{f: {lv}}}, target: voice}}\n"
            for i, lv in enumerate("xxxy")
        )
        + "    order: {max_run: {f: 1}}\n",
    )
    (mini_dir / "experiment.yaml").write_text(text, encoding="utf-8")
    with pytest.raises(DefinitionError) as info:
        import_experiment(db.session, mini_dir / "experiment.yaml", owner=owner, store=_store(app))
    assert "max_run" in str(info.value) and "f" in str(info.value)
    assert db.session.scalar(sa.select(sa.func.count()).select_from(Experiment)) == 0


SPOKEN = """\
slug: spoken
title: Spoken
consent: Yes.
media:
  happy_full: {speak: {text: "Bra!", emotion: happy}}
  happy_half: {speak: {text: "Bra!", emotion: happy, intensity: 50}}
blocks:
  - id: b
    kind: forced_choice
    choices: [{id: happy, label: Happy, key: "1"}, {id: sad, label: Sad, key: "2"}]
    trials:
      - {id: full, target: happy_full}
      - {id: half, target: happy_half}
"""


def test_speak_clips_are_made_at_import_with_the_intensity_the_definition_gives(
    app, owner, tmp_path
):
    import json

    path = tmp_path / "experiment.yaml"
    path.write_text(SPOKEN, encoding="utf-8")
    result = import_experiment(db.session, path, owner=owner, store=_store(app))
    assert result.clips == 2
    records = {c.clip_id: c for c in result.experiment.clips}
    assert {c.clip_type for c in records.values()} == {"head"}

    def track_of(clip_id: str) -> dict:
        track = records[clip_id].track
        stored = _store(app).path_for(track.sha256, track.extension)
        return json.loads(stored.read_text(encoding="utf-8"))

    full, half = track_of("happy_full"), track_of("happy_half")
    assert (full["face"]["intensity"], half["face"]["intensity"]) == (1.0, 0.5)
    # The same voice; the smile (AU12, lip corners raised) about half as strong at 50 %.
    assert records["happy_full"].media.sha256 == records["happy_half"].media.sha256
    corner = full["names"].index("raise_l_cornerlip")
    smile = [sum(f[corner] for f in t["frames"]) / len(t["frames"]) for t in (full, half)]
    assert smile[0] > 50 and 0.4 < smile[1] / smile[0] < 0.6, smile


def test_a_speak_clip_that_cannot_be_made_is_refused_and_nothing_is_stored(app, owner, tmp_path):
    path = tmp_path / "experiment.yaml"
    path.write_text(SPOKEN.replace("emotion: happy}}", "emotion: smug}}", 1), encoding="utf-8")
    with pytest.raises(DefinitionError) as caught:
        import_experiment(db.session, path, owner=owner, store=_store(app))
    assert any(
        i.path == "media.happy_full.speak" and "smug" in i.message for i in caught.value.issues
    )
    assert db.session.scalar(sa.select(sa.func.count()).select_from(Experiment)) == 0
