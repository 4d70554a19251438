"""Opening a corpus: from its manifest, or by scanning a folder laid out by convention."""

import json
import shutil

import pytest

from synthesis.corpus import load_recordings, open_corpus, read_markers
from synthesis.fap import MEASURED_FAPS
from synthesis.simulator import write_corpus


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sim")
    write_corpus(folder, emotions=("sad", "happy"), sentences=3, test_sentences=1, seed=9)
    return folder


def test_manifest_splits_and_tracks(corpus) -> None:
    opened = open_corpus(corpus)
    assert opened.emotions() == ["sad", "happy"]
    train, test = load_recordings(opened, "sad")
    assert [len(train), len(test)] == [2, 1]
    assert train[0].tracks.names == MEASURED_FAPS
    assert train[0].phones[0].symbol == "_"
    with pytest.raises(ValueError, match="no recordings of 'fear'"):
        load_recordings(opened, "fear")


def test_folder_without_manifest_is_scanned(corpus, tmp_path) -> None:
    copy = tmp_path / "copy"
    shutil.copytree(corpus, copy)
    (copy / "corpus.json").unlink()
    opened = open_corpus(copy, test_count=1)
    assert opened.alphabet is None
    train, test = load_recordings(opened, "happy")
    assert [r.name for r in test] == ["happy_003"]
    assert len(train) == 2


def test_marker_names_map_a_foreign_marker_set(corpus, tmp_path) -> None:
    manifest = json.loads((corpus / "corpus.json").read_text())
    data = read_markers(corpus / manifest["neutral"], {"ear_l": "LEFT_EAR"})
    assert "ear_l" in data.labels  # the file says ear_l, so nothing is renamed
    renamed = read_markers(corpus / manifest["neutral"], {"left_ear": "ear_l"})
    assert "left_ear" in renamed.labels and "ear_l" not in renamed.labels


def test_not_a_corpus(tmp_path) -> None:
    with pytest.raises(ValueError, match="no corpus.json"):
        open_corpus(tmp_path)
    (tmp_path / "corpus.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(ValueError, match="not an avlab-mocap-corpus"):
        open_corpus(tmp_path)
