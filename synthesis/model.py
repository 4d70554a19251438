"""The articulatory control model of one emotion: time-aligned phonemes -> FAP tracks.

A model holds a PCA basis of the measured FAPs (mean + components) and, for each component and
each viseme class, one Cohen-Massaro parameter set (target, alpha, theta, phi, c); FAPs that
motion capture cannot measure (the tongue tip) come from hand-set rules in the same form. The
file format (JSON, ``avlab-articulation-model`` version 1) is described in synthesis/README.md.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from synthesis.articulation import VisemeParameters
from synthesis.coarticulation import Segments, trajectory
from synthesis.fap import FAP_NAMES, FapTracks
from synthesis.phones import Phone
from synthesis.visemes import VISEMES, viseme_table, visemes_of

FORMAT = "avlab-articulation-model"
VERSION = 1
_FIELDS = ("target", "alpha", "theta", "phi", "shape")
# Significant digits kept in the JSON file: far below the noise of any measurement.
_DIGITS = 6


@dataclass(frozen=True)
class VisemeSequence:
    """The segments of an utterance as viseme indices and centre times, sorted by centre."""

    viseme: np.ndarray  # (S,) index into VISEMES
    centre: np.ndarray  # (S,) seconds


def viseme_sequence(phones: Sequence[Phone], alphabet: str | None = None) -> VisemeSequence:
    """Return the viseme segments of phones; a diphthong becomes two half-length segments."""
    index = {v: i for i, v in enumerate(VISEMES)}
    visemes: list[int] = []
    centres: list[float] = []
    for phone in phones:
        classes = visemes_of(phone.symbol, alphabet)
        step = phone.duration / len(classes)
        for k, viseme in enumerate(classes):
            visemes.append(index[viseme])
            centres.append(phone.start + (k + 0.5) * step)
    if not visemes:
        raise ValueError("an utterance needs at least one phone")
    order = np.argsort(centres, kind="stable")
    return VisemeSequence(np.array(visemes)[order], np.array(centres, dtype=float)[order])


def segments_of(sequence: VisemeSequence, params: VisemeParameters) -> Segments:
    """Return each segment's parameters by looking up its viseme's row."""
    rows = sequence.viseme
    return Segments(
        sequence.centre,
        params.target[rows],
        params.alpha[rows],
        params.theta[rows],
        params.phi[rows],
        params.shape[rows],
    )


def frame_times(duration: float, fps: float) -> np.ndarray:
    """Return the frame times i / fps covering [0, duration]."""
    return np.arange(int(np.floor(duration * fps + 1e-9)) + 1) / fps


@dataclass(frozen=True)
class ArticulationModel:
    """A trained (or hand-set) articulatory control model for one emotion."""

    emotion: str
    fap_names: tuple[str, ...]  # FAPs spanned by the components (the measured ones)
    mean: np.ndarray  # (len(fap_names),)
    components: np.ndarray  # (K, len(fap_names)), rows orthonormal
    params: VisemeParameters  # (V, K), one set per viseme and component
    rule_names: tuple[str, ...] = ()  # FAPs modelled directly by hand-set rules
    rules: VisemeParameters | None = None  # (V, len(rule_names))
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def n_components(self) -> int:
        """Return the number of modelled principal components."""
        return int(self.components.shape[0])

    def component_tracks(
        self, sequence: VisemeSequence, times: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return the predicted components (F, K) and rule FAPs (F, R) at the given times."""
        params = (
            self.params
            if self.rules is None
            else VisemeParameters.concat([self.params, self.rules])
        )
        z = trajectory(times, segments_of(sequence, params))
        return z[:, : self.n_components], z[:, self.n_components :]

    def predict(
        self,
        phones: Sequence[Phone],
        *,
        fps: float = 60.0,
        duration: float | None = None,
        alphabet: str | None = None,
    ) -> FapTracks:
        """Return FAP tracks (all FAP_NAMES) for time-aligned phones, frames covering [0, duration].

        ``duration`` defaults to the last phone's end; ``alphabet`` is passed to
        ``synthesis.visemes.visemes_of`` (None: eSpeak, then IPA, then ARPAbet).
        """
        if not phones:
            raise ValueError("predict needs at least one phone")
        end = phones[-1].end if duration is None else duration
        times = frame_times(end, fps)
        components, ruled = self.component_tracks(viseme_sequence(phones, alphabet), times)
        measured = self.mean[None, :] + components @ self.components
        values = np.zeros((times.size, len(FAP_NAMES)))
        for j, name in enumerate(self.fap_names):
            values[:, FAP_NAMES.index(name)] = measured[:, j]
        for j, name in enumerate(self.rule_names):
            values[:, FAP_NAMES.index(name)] = ruled[:, j]
        return FapTracks(fps, FAP_NAMES, values, self.emotion)

    def to_dict(self) -> dict[str, Any]:
        """Return the model as the plain JSON-ready dict of the file format."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "emotion": self.emotion,
            "info": self.info,
            "visemes": list(VISEMES),
            "viseme_table": viseme_table(),
            "fap_names": list(self.fap_names),
            "pca": {"mean": _rounded(self.mean), "components": _rounded(self.components)},
            "components": _params_dict(self.params),
            "rule_names": list(self.rule_names),
            "rules": None if self.rules is None else _params_dict(self.rules),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ArticulationModel:
        """Return the model stored in a dict of the file format."""
        if data.get("format") != FORMAT or data.get("version") != VERSION:
            raise ValueError(f"not an {FORMAT} version {VERSION} file")
        if tuple(data["visemes"]) != VISEMES:
            raise ValueError("the model's viseme classes differ from synthesis.visemes.VISEMES")
        return cls(
            emotion=data["emotion"],
            fap_names=tuple(data["fap_names"]),
            mean=np.array(data["pca"]["mean"], dtype=float),
            components=np.array(data["pca"]["components"], dtype=float).reshape(
                -1, len(data["fap_names"])
            ),
            params=_params_from(data["components"]),
            rule_names=tuple(data["rule_names"]),
            rules=None if data["rules"] is None else _params_from(data["rules"]),
            info=dict(data.get("info", {})),
        )

    def save(self, path: str | Path) -> None:
        """Write the model as a JSON file."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1, ensure_ascii=False) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> ArticulationModel:
        """Read a model from a JSON file written by save()."""
        return cls.from_dict(json.loads(Path(path).read_text()))


def _rounded(values: np.ndarray) -> list[Any]:
    return np.vectorize(lambda x: float(f"{x:.{_DIGITS}g}"))(np.asarray(values)).tolist()


def _params_dict(params: VisemeParameters) -> dict[str, Any]:
    return {name: _rounded(getattr(params, name)) for name in _FIELDS}


def _params_from(data: dict[str, Any]) -> VisemeParameters:
    arrays = [np.array(data[name], dtype=float).reshape(len(VISEMES), -1) for name in _FIELDS]
    return VisemeParameters(*arrays)


def shipped_emotions() -> tuple[str, ...]:
    """Return the emotions of the models shipped in synthesis/models/."""
    folder = resources.files("synthesis") / "models"
    names = [p.name.removesuffix(".json") for p in folder.iterdir() if p.name.endswith(".json")]
    return tuple(sorted(names))


def load_shipped(emotion: str) -> ArticulationModel:
    """Return the shipped model of an emotion (trained on the simulated corpus; see README)."""
    path = resources.files("synthesis") / "models" / f"{emotion}.json"
    if not path.is_file():
        raise ValueError(f"no shipped model for {emotion!r}; shipped: {shipped_emotions()}")
    return ArticulationModel.from_dict(json.loads(path.read_text()))
