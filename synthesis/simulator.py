"""A simulated expressive motion-capture corpus, generated from known per-emotion models.

No public expressive motion-capture corpus can be fetched here, so this writes one: for each
emotion, Swedish sentences (words as eSpeak NG's Swedish voice transcribes them) with plausible
phone durations; FAP tracks from the known ground truth (``synthesis.expressions``: articulation
plus FACS expression) with smooth noise and a per-sentence expression intensity; the markers those
FAPs move on a neutral face; rigid head motion; marker noise; and real files (Qualisys TSV or
C3D, and Praat TextGrid, CSV or HTK labels) with a ``corpus.json`` manifest.
Training on it must recover the ground truth (tests/synthesis/test_training.py).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

from synthesis.articulation import tongue_rules
from synthesis.expressions import EMOTIONS, emotion_parameters, expression_offsets
from synthesis.fap import FAP_NAMES, MEASURED_FAPS, FapTracks
from synthesis.labels import write_labels
from synthesis.mocap.c3d_io import write_c3d
from synthesis.mocap.headframe import rotation_from_angles
from synthesis.mocap.markers import (
    FACE_MARKERS,
    MARKERS,
    MarkerData,
    displacement_matrix,
    fapu_of,
    neutral_positions,
)
from synthesis.mocap.qualisys import write_tsv
from synthesis.model import ArticulationModel
from synthesis.phones import Phone
from synthesis.visemes import viseme_of

CORPUS_FORMAT = "avlab-mocap-corpus"

# Words of 25 Swedish sentences as eSpeak NG (voice "sv", espeakng-loader 0.2.4) transcribes
# them, stress marks kept; sentences are drawn from these.
WORDS: tuple[str, ...] = (
    "l 'I N S; Y: p ,I N",
    "E: R",
    "E n",
    "s t 'A: d",
    "i: ;",
    "'W s t E- R j 'W t l a n d",
    "j A: g",
    "h 'e: t E- R",
    "'a n a",
    "O k",
    "b 'u: R",
    "i:",
    "s t 'O k h O l m",
    "sx 'u-",
    "sx 'W sx u- k ,a",
    "sx 'Y: m E: n",
    "sx 'W t: E- s",
    "A: v",
    "sx 'Y: n a",
    "sx 'u- k sx Y: t ,E s. k u: R",
    "d e: t",
    "R E- N n 'a R",
    "'u- t E-",
    "'I d ,A: g",
    "m 'E n",
    "m 'O R g O n",
    "b l 'i: R",
    "s 'u: l",
    "k a n",
    "d u-",
    "j 'E l p a",
    "m 'E j",
    "m e: d",
    "v 'E s k a n",
    "h U n",
    "S; 'Y: p t E-",
    "S; 'u- g u:",
    "R 'Y: d a",
    "R 'u: s O R",
    "p o:",
    "t 'O R j E- t",
    "'8 n i: v ,E s. I t ,e: t E- t",
    "l 'I g E- R",
    "n 'E: R a",
    "j ,E R n v E- g s t a sx 'u: n E- n",
    "f 'y: R a",
    "g l 'A: d a",
    "'8 N a R",
    "h 'O p a d E-",
    "'Y: v E- R",
    "s t 'A: k E- t E- t",
    "v i: ;",
    "'E: t E- R",
    "f R 'u- k O s t",
    "k l 'O k: a n",
    "v 'a R j E-",
    "p 'O j k E- n",
    "s p R 'a N",
    "s n 'a b t",
    "j 'e: n O m",
    "s k 'u: j E- n",
    "h 'u- R",
    "m 'y k E- t",
    "k 'O s t a R",
    "k 'O p",
    "k 'a f E-",
    "'E t",
    "t v 'o:",
    "t R 'e:",
    "f 'E m",
    "s 'E k s",
    "'O t: a",
    "n 'i: ; u:",
    "t 'i: ; u:",
    "S; 'u: t a n",
    "b l 'o:",
    "b 'y: k s u: R n ,a",
    "g R 'Y: n a",
    "m 'u: R m u: R",
    "b 'A: k a R",
    "b '8 l a R",
    "k 'a R d E- m ,8 m a",
    "f l 'I k: a n",
    "l 'E: s E- R",
    "b 'u: k",
    "O m",
    "h 'E s t a R",
    "v 'I l k E- n",
    "v 'a k: E- R",
    "d 'A: g",
    "s 'E b R a n",
    "j 'i: R a f E- n",
    "j 'u- R p a R k E- n",
    "m 'a n E- n",
    "v i: d",
    "d 'I s k E- n",
    "v A: R",
    "v 'E l d I k t",
    "t R 'W t",
    "b j 'W R n",
    "'W R j a n",
    "'y: v U n E-",
    "'o: k t E-",
    "b '8 s",
    "t I l",
    "j 'Y: t E- b ,O R j",
    "t 'a k",
    "s 'o:",
    "f Y: R",
    "j 'E l p E- n",
    "t 'y k: E- R",
    "a t",
    "s 'I m a",
    "sx 'Y: n",
    "s 'O m a R E- n",
    "sx 'E: f E- n",
    "S; 'Y: R",
    "g 'u- l",
    "b 'i: l",
    "S; 'E R l E- k",
    "S; 'y R k a",
    "S; 'u: l",
    "S; 'E n s t",
    "sx 'E R n a",
    "sx 'E p",
    "S 'a k",
    "g a R 'A: S",
    "f 'o: g l a R n ,a",
    "sx '8 N E- R",
    "t R 'E: d E- n",
    "b 'A: R n",
    "b 'u: R d",
    "k 'O t",
    "f 'O s.",
    "k 'a R l",
    "t 'u: S d A: g",
    "m 'u: R d",
)

# Speaking rate per emotion (phone durations are multiplied by it): sad speech is slow.
TEMPO: dict[str, float] = {
    "neutral": 1.0,
    "happy": 0.95,
    "sad": 1.15,
    "angry": 0.92,
    "surprise": 1.0,
    "fear": 0.95,
    "disgust": 1.08,
}

# The lab: Qualisys' Z is up; the speaker faces lab +X with the head about 1.6 m above the floor.
_HEAD_TO_LAB = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]).T
_HEAD_IN_LAB = np.array([500.0, 0.0, 1600.0])


@dataclass(frozen=True)
class SimulationSettings:
    """Noise and motion of the simulated recordings."""

    frame_rate: float = 60.0
    fap_noise: float = 3.0  # FAP units, smooth (AR(1), coefficient 0.7)
    marker_noise: float = 0.1  # mm, white, per coordinate ("sub-millimetre accuracy")
    expression_jitter: float = 0.05  # relative sd of a sentence's expression intensity
    head_rotation_deg: tuple[float, float, float] = (4.0, 6.0, 2.0)  # pitch, yaw, roll sd
    head_translation_mm: float = 5.0
    words: tuple[int, int] = (3, 7)


def true_model(emotion: str) -> ArticulationModel:
    """Return the simulator's ground truth for an emotion as a model (components = the FAPs)."""
    full = emotion_parameters(emotion)
    measured = [FAP_NAMES.index(n) for n in MEASURED_FAPS]
    return ArticulationModel(
        emotion=emotion,
        fap_names=MEASURED_FAPS,
        mean=np.zeros(len(MEASURED_FAPS)),
        components=np.eye(len(MEASURED_FAPS)),
        params=full.take(measured),
        rule_names=("raise_tongue_tip",),
        rules=tongue_rules(),
        info={"source": "ground truth of synthesis.simulator (hand-set, not trained)"},
    )


def phone_duration(symbol: str, rng: np.random.Generator, tempo: float = 1.0) -> float:
    """Return a plausible duration (s) for a phone: long vowels longest, stops with closure."""
    viseme = viseme_of(symbol)
    base = symbol.lstrip("',")
    if viseme in ("ii", "ih", "ee", "ae", "yy", "oe", "uu", "uh", "oo", "aa", "a", "schwa"):
        low, high = (0.11, 0.17) if base.endswith(":") else (0.06, 0.10)
        if viseme == "schwa":
            low, high = 0.045, 0.07
    elif viseme in ("PP", "DD", "KK"):
        low, high = 0.06, 0.10
    elif viseme == "HH":
        low, high = 0.04, 0.07
    else:
        low, high = 0.05, 0.09
    if base.endswith(":") and viseme not in ("ii", "yy", "uu", "uh", "oo", "aa", "ee", "oe", "ae"):
        low, high = low * 1.5, high * 1.5  # geminate consonant
    return float(rng.uniform(low, high)) * tempo


def simulate_phones(
    rng: np.random.Generator, *, tempo: float = 1.0, words: tuple[int, int] = (3, 7)
) -> list[Phone]:
    """Return a random sentence of WORDS as time-aligned phones, with pauses at both ends."""
    chosen = rng.choice(len(WORDS), size=int(rng.integers(words[0], words[1] + 1)))
    symbols: list[str] = ["_"]
    for k, index in enumerate(chosen):
        symbols += WORDS[index].split()
        if k < len(chosen) - 1 and rng.random() < 0.2:
            symbols.append("_!")  # a short pause between words
    symbols.append("_")
    phones: list[Phone] = []
    start = 0.0
    for symbol in symbols:
        if symbol == "_":
            duration = float(rng.uniform(0.25, 0.35))
        elif symbol == "_!":
            duration = float(rng.uniform(0.08, 0.15)) * tempo
        else:
            duration = phone_duration(symbol, rng, tempo)
        phones.append(Phone(symbol, round(start, 4), round(start + duration, 4)))
        start += duration
    return [Phone(p.symbol, p.start, p.end) for p in phones]


def simulate_faps(
    emotion: str,
    phones: list[Phone],
    rng: np.random.Generator,
    settings: SimulationSettings = SimulationSettings(),
) -> tuple[FapTracks, FapTracks]:
    """Return the true (noise-free) and the performed FAP tracks of a sentence (all FAP_NAMES).

    The performed face adds a per-sentence expression intensity and smooth noise to the truth.
    """
    truth = true_model(emotion).predict(phones, fps=settings.frame_rate)
    jitter = rng.normal(0.0, settings.expression_jitter)
    white = rng.normal(0.0, settings.fap_noise, truth.values.shape)
    smooth = lfilter([np.sqrt(1 - 0.7**2)], [1.0, -0.7], white, axis=0)
    performed = truth.values + jitter * expression_offsets(emotion)[None, :] + smooth
    return truth, FapTracks(truth.fps, truth.names, performed, emotion)


def head_motion(
    n_frames: int, rng: np.random.Generator, settings: SimulationSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Return smooth random head angles (F, 3) in radians and translations (F, 3) in mm."""
    t = np.arange(n_frames) / settings.frame_rate

    def wander(sd: float) -> np.ndarray:
        # A few slow sinusoids (0.1-0.8 Hz) with random phases; unit variance overall.
        freqs = rng.uniform(0.1, 0.8, 3)
        phases = rng.uniform(0, 2 * np.pi, 3)
        return (
            sd * np.sin(2 * np.pi * freqs[None] * t[:, None] + phases[None]).sum(1) / np.sqrt(1.5)
        )

    angles = np.stack([wander(np.deg2rad(sd)) for sd in settings.head_rotation_deg], axis=1)
    shift = np.stack([wander(settings.head_translation_mm) for _ in range(3)], axis=1)
    return angles, shift


def faps_to_markers(
    faps: FapTracks,
    rng: np.random.Generator,
    settings: SimulationSettings = SimulationSettings(),
    *,
    still: bool = False,
) -> tuple[MarkerData, np.ndarray]:
    """Return lab marker trajectories for FAP tracks on the built-in neutral face, and head angles.

    ``still`` keeps the head at its neutral pose (no rigid motion), for the neutral recording.
    """
    rest = neutral_positions()
    fapu = fapu_of(dict(zip(MARKERS, rest, strict=True)))
    measured = faps.select(MEASURED_FAPS).values
    n_frames = measured.shape[0]
    face = (measured @ displacement_matrix(fapu).T).reshape(n_frames, len(FACE_MARKERS), 3)
    head = np.repeat(rest[None], n_frames, axis=0)
    head[:, [MARKERS.index(m) for m in FACE_MARKERS], :] += face
    if still:
        angles, shift = np.zeros((n_frames, 3)), np.zeros((n_frames, 3))
    else:
        angles, shift = head_motion(n_frames, rng, settings)
    moved = np.einsum("fij,fmj->fmi", rotation_from_angles(angles), head) + shift[:, None, :]
    lab = moved @ _HEAD_TO_LAB.T + _HEAD_IN_LAB
    lab += rng.normal(0.0, settings.marker_noise, lab.shape)
    return MarkerData(settings.frame_rate, MARKERS, lab), angles


def _write_markers(data: MarkerData, path: Path, marker_format: str) -> None:
    if marker_format == "tsv":
        write_tsv(data, path, description="simulated by synthesis.simulator")
    elif marker_format == "c3d":
        write_c3d(data, path)
    else:
        raise ValueError(f"marker format must be 'tsv' or 'c3d', got {marker_format!r}")


_LABEL_SUFFIX = {"textgrid": ".TextGrid", "csv": ".csv", "htk": ".lab"}


def write_corpus(
    out_dir: str | Path,
    *,
    emotions: tuple[str, ...] = EMOTIONS,
    sentences: int = 70,
    test_sentences: int = 10,
    seed: int = 0,
    marker_format: str = "tsv",
    label_format: str = "textgrid",
    settings: SimulationSettings = SimulationSettings(),
) -> Path:
    """Write a simulated corpus (markers, labels, corpus.json) and return the manifest's path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    suffix = "." + marker_format
    rest = FapTracks(settings.frame_rate, FAP_NAMES, np.zeros((120, len(FAP_NAMES))))
    _write_markers(
        faps_to_markers(rest, rng, settings, still=True)[0], out / f"neutral{suffix}", marker_format
    )
    recordings = []
    for emotion in emotions:
        (out / emotion).mkdir(exist_ok=True)
        for k in range(sentences):
            name = f"{emotion}_{k + 1:03d}"
            phones = simulate_phones(rng, tempo=TEMPO[emotion], words=settings.words)
            _, performed = simulate_faps(emotion, phones, rng, settings)
            markers, _ = faps_to_markers(performed, rng, settings)
            marker_path = out / emotion / f"{name}{suffix}"
            label_path = out / emotion / f"{name}{_LABEL_SUFFIX[label_format]}"
            _write_markers(markers, marker_path, marker_format)
            write_labels(phones, label_path, duration=performed.duration)
            recordings.append(
                {
                    "id": name,
                    "emotion": emotion,
                    "markers": str(marker_path.relative_to(out)),
                    "labels": str(label_path.relative_to(out)),
                    "split": "test" if k >= sentences - test_sentences else "train",
                }
            )
    manifest = {
        "format": CORPUS_FORMAT,
        "version": 1,
        "simulated": True,
        "description": "simulated by synthesis.simulator from known per-emotion models; "
        "not real motion capture",
        "seed": seed,
        "settings": asdict(settings),
        "neutral": f"neutral{suffix}",
        "lab_up": [0.0, 0.0, 1.0],
        "label_alphabet": "espeak",
        "marker_names": None,
        "recordings": recordings,
    }
    path = out / "corpus.json"
    path.write_text(json.dumps(manifest, indent=1) + "\n")
    return path
