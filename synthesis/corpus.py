"""Reading a motion-capture corpus: a manifest, a neutral recording, labelled recordings.

A corpus is a folder with ``corpus.json`` (format ``avlab-mocap-corpus``, version 1; the
simulator writes one, and one is easy to write by hand for a real corpus):

    {"format": "avlab-mocap-corpus", "version": 1,
     "neutral": "neutral.tsv",                 # the speaker at rest: FAPU and neutral face
     "lab_up": [0, 0, 1],                      # the lab's vertical (Qualisys: Z)
     "label_alphabet": "espeak",               # or "ipa", "arpabet", null (guess)
     "marker_names": {"ear_l": "LEAR", ...},   # our marker -> the file's label; null if same
     "recordings": [{"id": "happy_001", "emotion": "happy", "markers": "happy/happy_001.c3d",
                     "labels": "happy/happy_001.TextGrid", "split": "train"}, ...]}

Without a manifest the folder is scanned: ``neutral.tsv|c3d`` and ``<emotion>/<id>.tsv|c3d``
with labels of the same stem (.TextGrid, .csv or .lab); the last ``test_count`` recordings of
each emotion (by name) are the test split.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from synthesis.labels import read_labels
from synthesis.mocap.c3d_io import read_c3d
from synthesis.mocap.extract import NeutralFace, extract_faps, neutral_face
from synthesis.mocap.markers import MarkerData
from synthesis.mocap.qualisys import read_tsv
from synthesis.training import Recording

_MARKER_SUFFIXES = (".tsv", ".c3d")
_LABEL_SUFFIXES = (".TextGrid", ".textgrid", ".csv", ".lab")


@dataclass(frozen=True)
class Corpus:
    """A corpus manifest with paths resolved against its folder."""

    root: Path
    manifest: dict[str, Any]

    @property
    def alphabet(self) -> str | None:
        """Return the alphabet of the label files (None: guess per symbol)."""
        return self.manifest.get("label_alphabet")

    def emotions(self) -> list[str]:
        """Return the emotions that have recordings, in manifest order."""
        return list(dict.fromkeys(r["emotion"] for r in self.manifest["recordings"]))


def read_markers(path: str | Path, marker_names: dict[str, str] | None = None) -> MarkerData:
    """Read a TSV or C3D marker file, renaming the file's labels to ours if a mapping is given."""
    path = Path(path)
    data = read_c3d(path) if path.suffix.lower() == ".c3d" else read_tsv(path)
    if marker_names:
        rename = {theirs: ours for ours, theirs in marker_names.items()}
        data = MarkerData(
            data.frame_rate, tuple(rename.get(n, n) for n in data.labels), data.positions
        )
    return data


def open_corpus(root: str | Path, *, test_count: int = 10) -> Corpus:
    """Return the corpus in a folder, from its corpus.json or by scanning the folder."""
    root = Path(root)
    manifest_path = root / "corpus.json"
    if manifest_path.is_file():
        manifest = json.loads(manifest_path.read_text())
        if manifest.get("format") != "avlab-mocap-corpus":
            raise ValueError(f"{manifest_path}: not an avlab-mocap-corpus manifest")
        return Corpus(root, manifest)
    return Corpus(root, _scan(root, test_count))


def _scan(root: Path, test_count: int) -> dict[str, Any]:
    neutral = [p for p in (root / f"neutral{s}" for s in _MARKER_SUFFIXES) if p.is_file()]
    if not neutral:
        raise ValueError(f"{root}: no corpus.json and no neutral.tsv or neutral.c3d")
    recordings = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        markers = sorted(p for p in folder.iterdir() if p.suffix.lower() in _MARKER_SUFFIXES)
        for k, marker_path in enumerate(markers):
            labels = [marker_path.with_suffix(s) for s in _LABEL_SUFFIXES]
            found = [p for p in labels if p.is_file()]
            if not found:
                continue
            recordings.append(
                {
                    "id": marker_path.stem,
                    "emotion": folder.name,
                    "markers": str(marker_path.relative_to(root)),
                    "labels": str(found[0].relative_to(root)),
                    "split": "test" if k >= len(markers) - test_count else "train",
                }
            )
    return {"neutral": neutral[0].name, "label_alphabet": None, "recordings": recordings}


def corpus_neutral(corpus: Corpus) -> NeutralFace:
    """Return the speaker's neutral face from the corpus' neutral recording."""
    lab_up = tuple(corpus.manifest.get("lab_up") or (0.0, 0.0, 1.0))
    markers = read_markers(
        corpus.root / corpus.manifest["neutral"], corpus.manifest.get("marker_names")
    )
    return neutral_face(markers, lab_up)  # type: ignore[arg-type]


def load_recordings(
    corpus: Corpus, emotion: str, neutral: NeutralFace | None = None
) -> tuple[list[Recording], list[Recording]]:
    """Return the train and test recordings of one emotion as phones + measured FAP tracks."""
    neutral = neutral if neutral is not None else corpus_neutral(corpus)
    split: dict[str, list[Recording]] = {"train": [], "test": []}
    entries = [r for r in corpus.manifest["recordings"] if r["emotion"] == emotion]
    if not entries:
        raise ValueError(f"the corpus has no recordings of {emotion!r}; it has {corpus.emotions()}")
    for entry in entries:
        markers = read_markers(corpus.root / entry["markers"], corpus.manifest.get("marker_names"))
        tracks = extract_faps(markers, neutral, emotion=emotion).faps
        phones = read_labels(corpus.root / entry["labels"])
        split[entry.get("split", "train")].append(Recording(entry["id"], phones, tracks))
    return split["train"], split["test"]
