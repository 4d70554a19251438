"""Marker trajectories -> FAP tracks: head-fixed frame, neutral face, FAPU, linear relations.

The steps of the paper's pre-processing (section 4.2): (1) fill short marker gaps by linear
interpolation; (2) carry each frame's reference markers onto their neutral positions by a
rigid transform, which removes global head motion and gives the head rotation angles;
(3) express the markers in the head-fixed frame of the neutral recording; (4) subtract the
neutral face; (5) solve the marker/FAP relations of ``synthesis.mocap.markers`` (least squares
over all face markers) and divide by the speaker's FAPU, measured on the neutral face.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synthesis.fap import MEASURED_FAPS, FapTracks, Fapu
from synthesis.mocap.headframe import (
    LAB_UP,
    HeadAxes,
    head_angles,
    head_axes,
    rigid_transforms,
)
from synthesis.mocap.markers import (
    FACE_MARKERS,
    MARKERS,
    REFERENCE_MARKERS,
    MarkerData,
    displacement_matrix,
    fapu_of,
)


@dataclass(frozen=True)
class NeutralFace:
    """The speaker's neutral face: its head frame, marker positions in it (mm) and FAPU."""

    axes: HeadAxes
    reference_lab: np.ndarray  # (4, 3) reference markers in the lab, neutral pose
    face: dict[str, np.ndarray]  # marker -> head-frame position
    fapu: Fapu


@dataclass(frozen=True)
class Extraction:
    """FAP tracks of one recording and the global head motion that was removed from it."""

    faps: FapTracks  # MEASURED_FAPS
    head_rotation: np.ndarray  # (F, 3) pitch, yaw, roll in radians, relative to neutral
    head_translation: np.ndarray  # (F, 3) mm, in head coordinates


def fill_gaps(positions: np.ndarray) -> np.ndarray:
    """Return positions (F, M, 3) with NaN runs linearly interpolated (held at the ends)."""
    filled = np.array(positions, dtype=float)
    frames = np.arange(filled.shape[0])
    flat = filled.reshape(filled.shape[0], -1)
    for column in range(flat.shape[1]):
        lost = np.isnan(flat[:, column])
        if lost.all():
            raise ValueError("a marker is lost in every frame")
        if lost.any():
            flat[lost, column] = np.interp(frames[lost], frames[~lost], flat[~lost, column])
    return flat.reshape(filled.shape)


def neutral_face(recording: MarkerData, lab_up: tuple[float, float, float] = LAB_UP) -> NeutralFace:
    """Return the neutral face from a recording of the speaker at rest (median over frames)."""
    rest = np.nanmedian(fill_gaps(recording.select(MARKERS)), axis=0)
    positions = dict(zip(MARKERS, rest, strict=True))
    axes = head_axes(positions["ear_l"], positions["ear_r"], lab_up)
    face = {m: axes.to_head(p) for m, p in positions.items()}
    reference = np.array([positions[m] for m in REFERENCE_MARKERS])
    return NeutralFace(axes, reference, face, fapu_of(face))


def extract_faps(recording: MarkerData, neutral: NeutralFace, *, emotion: str) -> Extraction:
    """Return the FAP tracks (MEASURED_FAPS, FAP units) and head motion of one recording."""
    markers = fill_gaps(recording.select(MARKERS))
    reference = markers[:, [MARKERS.index(m) for m in REFERENCE_MARKERS], :]
    rotation, translation = rigid_transforms(reference, neutral.reference_lab)
    # Undo the head motion: every marker rides the same rigid transform as the references.
    stabilised = np.einsum("fij,fmj->fmi", rotation, markers) + translation[:, None, :]
    head = neutral.axes.to_head(stabilised)
    face_rows = [MARKERS.index(m) for m in FACE_MARKERS]
    rest = np.array([neutral.face[m] for m in FACE_MARKERS])
    displacement = (head[:, face_rows, :] - rest[None]).reshape(head.shape[0], -1)
    matrix = displacement_matrix(neutral.fapu)
    faps = np.linalg.lstsq(matrix, displacement.T, rcond=None)[0].T
    # The head's own rotation away from neutral, in head coordinates (inverse of the correction).
    in_head = np.einsum("ij,fkj,lk->fil", neutral.axes.axes, rotation, neutral.axes.axes)
    moved = neutral.axes.to_head(
        np.einsum("fji,fj->fi", rotation, neutral.axes.origin[None] - translation)
    )
    return Extraction(
        FapTracks(recording.frame_rate, MEASURED_FAPS, faps, emotion),
        head_angles(in_head),
        moved,
    )
