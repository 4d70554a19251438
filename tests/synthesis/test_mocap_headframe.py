"""Head-fixed frame: axes, rigid registration, head angles."""

import numpy as np

from synthesis.mocap.headframe import head_angles, head_axes, rigid_transforms, rotation_from_angles


def test_axes_follow_mpeg4_x_left_y_up_z_forward() -> None:
    # Speaker facing lab +X with Z up: the face's left is lab +Y.
    axes = head_axes(np.array([0.0, 75.0, 0.0]), np.array([0.0, -75.0, 0.0]), (0.0, 0.0, 1.0))
    np.testing.assert_allclose(axes.axes, [[0, 1, 0], [0, 0, 1], [1, 0, 0]], atol=1e-12)
    point = np.array([[10.0, 20.0, 30.0]])
    np.testing.assert_allclose(axes.to_lab(axes.to_head(point)), point)


def test_rigid_transform_recovers_a_known_motion() -> None:
    rng = np.random.default_rng(0)
    fixed = rng.normal(size=(4, 3)) * 50
    angles = np.array([[0.1, -0.2, 0.05], [0.0, 0.3, -0.1]])
    rotation = rotation_from_angles(angles)
    shift = np.array([[5.0, -3.0, 2.0], [0.0, 1.0, 0.0]])
    moving = np.einsum("fij,nj->fni", rotation, fixed) + shift[:, None, :]
    r, t = rigid_transforms(moving, fixed)
    back = np.einsum("fij,fnj->fni", r, moving) + t[:, None, :]
    np.testing.assert_allclose(back, np.broadcast_to(fixed, back.shape), atol=1e-9)
    np.testing.assert_allclose(head_angles(np.transpose(r, (0, 2, 1))), angles, atol=1e-9)
