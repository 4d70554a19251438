"""The facial marker set, its neutral geometry and the linear relations between markers and FAPs.

The set follows the paper's (29 markers, largely the MPEG-4 feature points, four of them
reference markers on the ears and forehead); these 26 are the ones the FAPs of
``synthesis.fap`` need. Coordinates are in the head-fixed frame of MPEG-4 (x to the face's
left, y up, z forward out of the face), in millimetres, origin between the ears.

One table, ``RELATIONS``, says how far each marker moves per FAP unit; extraction inverts it
(least squares over all face markers) and the simulator applies it, so the two cannot disagree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synthesis.fap import MEASURED_FAPS, Fapu

REFERENCE_MARKERS: tuple[str, ...] = ("ear_l", "ear_r", "forehead_l", "forehead_r")

# A typical adult face (mm), symmetric; only the simulator and tests use it as such, real
# recordings bring their own neutral face.
NEUTRAL_FACE: dict[str, tuple[float, float, float]] = {
    "ear_l": (75.0, 0.0, 0.0),
    "ear_r": (-75.0, 0.0, 0.0),
    "forehead_l": (25.0, 75.0, 85.0),
    "forehead_r": (-25.0, 75.0, 85.0),
    "brow_i_l": (17.0, 48.0, 96.0),
    "brow_i_r": (-17.0, 48.0, 96.0),
    "brow_o_l": (45.0, 47.0, 86.0),
    "brow_o_r": (-45.0, 47.0, 86.0),
    "eye_in_l": (15.0, 30.0, 92.0),
    "eye_in_r": (-15.0, 30.0, 92.0),
    "eye_out_l": (45.0, 30.0, 82.0),
    "eye_out_r": (-45.0, 30.0, 82.0),
    "lid_t_l": (30.0, 35.0, 93.0),
    "lid_t_r": (-30.0, 35.0, 93.0),
    "lid_b_l": (30.0, 25.0, 92.0),
    "lid_b_r": (-30.0, 25.0, 92.0),
    "cheek_l": (40.0, 5.0, 90.0),
    "cheek_r": (-40.0, 5.0, 90.0),
    "nose_tip": (0.0, -5.0, 120.0),
    "nose_l": (15.0, -10.0, 102.0),
    "nose_r": (-15.0, -10.0, 102.0),
    "lip_t": (0.0, -27.0, 110.0),
    "lip_b": (0.0, -35.0, 108.0),
    "corner_l": (25.0, -31.0, 98.0),
    "corner_r": (-25.0, -31.0, 98.0),
    "chin": (0.0, -65.0, 102.0),
}
MARKERS: tuple[str, ...] = tuple(NEUTRAL_FACE)
FACE_MARKERS: tuple[str, ...] = tuple(m for m in MARKERS if m not in REFERENCE_MARKERS)

_X, _Y, _Z = 0, 1, 2
# (marker, axis, FAP, millimetres per FAP unit as a multiple of that FAP's unit). The lower lip
# rides on the jaw (MPEG-4), so open_jaw moves it as well as the chin.
RELATIONS: tuple[tuple[str, int, str, float], ...] = (
    ("chin", _Y, "open_jaw", -1.0),
    ("lip_b", _Y, "open_jaw", -1.0),
    ("lip_b", _Y, "raise_b_midlip", 1.0),
    ("lip_t", _Y, "lower_t_midlip", -1.0),
    ("lip_b", _Z, "push_b_lip", 1.0),
    ("lip_t", _Z, "push_t_lip", 1.0),
    ("corner_l", _X, "stretch_l_cornerlip", 1.0),
    ("corner_r", _X, "stretch_r_cornerlip", -1.0),
    ("corner_l", _Y, "raise_l_cornerlip", 1.0),
    ("corner_r", _Y, "raise_r_cornerlip", 1.0),
    ("cheek_l", _Y, "lift_l_cheek", 1.0),
    ("cheek_r", _Y, "lift_r_cheek", 1.0),
    ("brow_i_l", _Y, "raise_l_i_eyebrow", 1.0),
    ("brow_i_r", _Y, "raise_r_i_eyebrow", 1.0),
    ("brow_o_l", _Y, "raise_l_o_eyebrow", 1.0),
    ("brow_o_r", _Y, "raise_r_o_eyebrow", 1.0),
    ("brow_i_l", _X, "squeeze_l_eyebrow", -1.0),
    ("brow_i_r", _X, "squeeze_r_eyebrow", 1.0),
    ("lid_t_l", _Y, "close_t_l_eyelid", -1.0),
    ("lid_t_r", _Y, "close_t_r_eyelid", -1.0),
    ("lid_b_l", _Y, "close_b_l_eyelid", 1.0),
    ("lid_b_r", _Y, "close_b_r_eyelid", 1.0),
    ("nose_l", _Y, "raise_nose", 1.0),
    ("nose_r", _Y, "raise_nose", 1.0),
)


@dataclass(frozen=True)
class MarkerData:
    """Marker trajectories: positions (n_frames, n_markers, 3) in mm, NaN where a marker is lost."""

    frame_rate: float
    labels: tuple[str, ...]
    positions: np.ndarray

    def __post_init__(self) -> None:
        positions = np.asarray(self.positions, dtype=float)
        if positions.ndim != 3 or positions.shape[1:] != (len(self.labels), 3):
            raise ValueError(f"positions must be (n_frames, {len(self.labels)}, 3)")
        object.__setattr__(self, "positions", positions)

    def select(self, names: tuple[str, ...]) -> np.ndarray:
        """Return the positions of the named markers, (n_frames, len(names), 3)."""
        missing = [n for n in names if n not in self.labels]
        if missing:
            raise ValueError(f"the recording lacks the markers {missing}")
        return self.positions[:, [self.labels.index(n) for n in names], :]


def neutral_positions() -> np.ndarray:
    """Return the built-in neutral face (len(MARKERS), 3) in head coordinates (mm)."""
    return np.array([NEUTRAL_FACE[m] for m in MARKERS])


def fapu_of(face: dict[str, np.ndarray]) -> Fapu:
    """Return the face-size units of a neutral face given as marker -> head-frame position (mm).

    ES: distance between the eye centres (midpoints of the eye corners); ENS: eye centre to
    nose tip, vertically; MNS: nose tip to the mouth (between the lip markers), vertically; MW:
    between the lip corners; IRISD: upper to lower eyelid of the open eye.
    """

    def eye(side: str) -> np.ndarray:
        return 0.5 * (np.asarray(face[f"eye_in_{side}"]) + np.asarray(face[f"eye_out_{side}"]))

    eyes_y = 0.5 * (eye("l")[1] + eye("r")[1])
    mouth_y = 0.5 * (face["lip_t"][1] + face["lip_b"][1])
    lids = [np.linalg.norm(np.subtract(face[f"lid_t_{s}"], face[f"lid_b_{s}"])) for s in "lr"]
    return Fapu(
        MNS=float(face["nose_tip"][1] - mouth_y),
        MW=float(np.linalg.norm(np.subtract(face["corner_l"], face["corner_r"]))),
        ENS=float(eyes_y - face["nose_tip"][1]),
        ES=float(np.linalg.norm(eye("l") - eye("r"))),
        IRISD=float(np.mean(lids)),
    )


def displacement_matrix(fapu: Fapu) -> np.ndarray:
    """Return M (len(FACE_MARKERS) * 3, len(MEASURED_FAPS)): marker mm per FAP unit.

    Row ``3 * i + axis`` belongs to FACE_MARKERS[i]; displacements = M @ faps.
    """
    unit = dict(zip(MEASURED_FAPS, fapu.scale(MEASURED_FAPS), strict=True))
    matrix = np.zeros((len(FACE_MARKERS) * 3, len(MEASURED_FAPS)))
    for marker, axis, fap, coef in RELATIONS:
        matrix[3 * FACE_MARKERS.index(marker) + axis, MEASURED_FAPS.index(fap)] += coef * unit[fap]
    return matrix
