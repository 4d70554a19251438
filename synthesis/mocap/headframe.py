"""The head-fixed frame: rigid head motion removed with the reference markers, and head angles.

Following the paper (section 4.2), every frame's markers are expressed in a coordinate system
fixed to the head, defined with the reference markers on the ears and forehead; the rigid motion
that carries the reference markers onto their neutral positions (Kabsch's least-squares
rotation) also gives the global head rotation angles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

# Qualisys calibrates the lab with Z up by default; the neutral recording's "up" comes from it.
LAB_UP: tuple[float, float, float] = (0.0, 0.0, 1.0)


@dataclass(frozen=True)
class HeadAxes:
    """The head-fixed frame in the lab: origin (3,) and rows x (left), y (up), z (forward)."""

    origin: np.ndarray
    axes: np.ndarray

    def to_head(self, lab_points: np.ndarray) -> np.ndarray:
        """Return lab points (..., 3) in head coordinates."""
        return (np.asarray(lab_points) - self.origin) @ self.axes.T

    def to_lab(self, head_points: np.ndarray) -> np.ndarray:
        """Return head-frame points (..., 3) in lab coordinates."""
        return np.asarray(head_points) @ self.axes + self.origin


def head_axes(
    ear_l: np.ndarray, ear_r: np.ndarray, lab_up: tuple[float, float, float] = LAB_UP
) -> HeadAxes:
    """Return the head frame of a neutral pose, with its origin between the ears.

    x runs from the right to the left ear, y is the lab's vertical made orthogonal to x, and
    z = x cross y points forward, out of the face.
    """
    x = np.asarray(ear_l, dtype=float) - np.asarray(ear_r, dtype=float)
    x /= np.linalg.norm(x)
    up = np.asarray(lab_up, dtype=float)
    y = up - (up @ x) * x
    y /= np.linalg.norm(y)
    z = np.cross(x, y)
    origin = 0.5 * (np.asarray(ear_l, dtype=float) + np.asarray(ear_r, dtype=float))
    return HeadAxes(origin, np.stack([x, y, z]))


def rigid_transforms(moving: np.ndarray, fixed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return R (F, 3, 3), t (F, 3) with fixed ~= R @ moving[f] + t, by least squares (Kabsch).

    ``moving`` is (F, N, 3), one set of N >= 3 reference points per frame; ``fixed`` is (N, 3).
    """
    moving = np.asarray(moving, dtype=float)
    fixed = np.asarray(fixed, dtype=float)
    moving_centre = moving.mean(axis=1)
    fixed_centre = fixed.mean(axis=0)
    covariance = np.einsum("fni,nj->fij", moving - moving_centre[:, None, :], fixed - fixed_centre)
    u, _, vt = np.linalg.svd(covariance)
    # A reflection is never a head movement: flip the weakest axis if the determinant is -1.
    sign = np.sign(np.linalg.det(np.einsum("fij,fjk->fik", u, vt)))
    vt[:, 2, :] *= sign[:, None]
    rotation = np.einsum("fij,fjk->fki", u, vt)
    translation = fixed_centre - np.einsum("fij,fj->fi", rotation, moving_centre)
    return rotation, translation


def head_angles(rotation_in_head: np.ndarray) -> np.ndarray:
    """Return pitch (about x), yaw (about y), roll (about z) in radians, (F, 3).

    ``rotation_in_head`` (F, 3, 3) is the head's rotation away from its neutral pose, in head
    coordinates; the angles are intrinsic yaw-pitch-roll (MPEG-4 head FAPs 48-50 use them, in
    units of 1e-5 rad).
    """
    yaw, pitch, roll = Rotation.from_matrix(rotation_in_head).as_euler("YXZ").T
    return np.stack([pitch, yaw, roll], axis=1)


def rotation_from_angles(angles: np.ndarray) -> np.ndarray:
    """Return rotations (F, 3, 3) from pitch, yaw, roll (F, 3) as head_angles() defines them."""
    angles = np.asarray(angles, dtype=float)
    return Rotation.from_euler("YXZ", angles[:, [1, 0, 2]]).as_matrix()
