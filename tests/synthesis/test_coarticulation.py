"""Cohen-Massaro dominance functions and trajectories (pure functions, checked on properties)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from synthesis.coarticulation import Segments, dominance, trajectory


def _segments(centres, targets, alpha=1.0, theta=15.0, phi=15.0, shape=1.0) -> Segments:
    centres = np.asarray(centres, dtype=float)
    targets = np.asarray(targets, dtype=float).reshape(len(centres), -1)

    def full(value):
        return np.broadcast_to(np.asarray(value, dtype=float).reshape(-1, 1), targets.shape).copy()

    return Segments(centres, targets, full(alpha), full(theta), full(phi), full(shape))


def test_dominance_peaks_at_alpha_at_the_centre() -> None:
    assert dominance(0.3, 0.3, 2.5, 10.0, 40.0, 1.5) == pytest.approx(2.5)


def test_equal_rates_give_a_symmetric_dominance() -> None:
    left = dominance(0.3 - 0.05, 0.3, 1.0, 12.0, 12.0, 1.2)
    right = dominance(0.3 + 0.05, 0.3, 1.0, 12.0, 12.0, 1.2)
    assert left == pytest.approx(right)


def test_theta_governs_before_and_phi_after_the_centre() -> None:
    before = dominance(0.2, 0.3, 1.0, 30.0, 5.0, 1.0)
    after = dominance(0.4, 0.3, 1.0, 30.0, 5.0, 1.0)
    assert before == pytest.approx(np.exp(-3.0))
    assert after == pytest.approx(np.exp(-0.5))


def test_shape_changes_the_slope_not_the_centre() -> None:
    assert dominance(0.3, 0.3, 1.0, 10.0, 10.0, 0.5) == dominance(0.3, 0.3, 1.0, 10.0, 10.0, 2.0)
    # Closer than 1 s, a larger exponent gives a flatter top (|tau|**2 < |tau|).
    assert dominance(0.35, 0.3, 1.0, 10.0, 10.0, 2.0) > dominance(0.35, 0.3, 1.0, 10.0, 10.0, 1.0)


def test_single_segment_gives_its_target_everywhere() -> None:
    z = trajectory(np.linspace(0, 1, 61), _segments([0.4], [[3.0, -7.0]]))
    np.testing.assert_allclose(z, np.tile([3.0, -7.0], (61, 1)))


def test_dominant_segment_wins() -> None:
    z = trajectory(np.array([0.25]), _segments([0.2, 0.3], [1.0, 0.0], alpha=[1000.0, 1.0]))
    assert z[0, 0] == pytest.approx(1.0, abs=1e-2)


def test_long_segments_reach_their_targets() -> None:
    centres = [0.5, 1.5, 2.5]
    z = trajectory(np.array(centres), _segments(centres, [0.0, 10.0, 0.0], theta=20, phi=20))
    np.testing.assert_allclose(z[:, 0], [0.0, 10.0, 0.0], atol=1e-6)


def test_transition_is_smooth_and_monotonic() -> None:
    times = np.arange(0, 1, 1 / 600)
    z = trajectory(times, _segments([0.3, 0.7], [0.0, 1.0], shape=1.5))[:, 0]
    assert np.all(np.diff(z) >= -1e-12)
    assert np.max(np.abs(np.diff(z))) < 0.02  # no jump between 600 fps frames


def test_anticipation_follows_theta_of_the_coming_segment() -> None:
    """A slow anticipatory rate of the next segment lets its shape start earlier."""
    times = np.array([0.45])
    early = trajectory(times, _segments([0.3, 0.7], [0.0, 1.0], theta=[15, 3], phi=[15, 15]))
    late = trajectory(times, _segments([0.3, 0.7], [0.0, 1.0], theta=[15, 30], phi=[15, 15]))
    assert early[0, 0] > 0.5 > late[0, 0]


def test_low_alpha_segment_inherits_its_neighbours_shape() -> None:
    """Rounding spreads over a transparent consonant (/h/, lips of /k/): "stew"."""
    centres = [0.2, 0.35, 0.5]
    z = trajectory(np.array([0.35]), _segments(centres, [1.0, 0.0, 1.0], alpha=[1, 0.01, 1]))
    assert z[0, 0] > 0.9


def test_far_frames_do_not_underflow() -> None:
    z = trajectory(np.array([0.0, 30.0]), _segments([10.0, 10.1], [1.0, 3.0], theta=80, phi=80))
    # exp(-800) underflows, but the ratio of the two dominances is exp(-8) at both ends.
    ratio = np.exp(-80 * 0.1)
    np.testing.assert_allclose(
        z[:, 0], [(1 + 3 * ratio) / (1 + ratio), (3 + ratio) / (1 + ratio)], rtol=1e-12
    )


def test_trajectory_needs_a_segment() -> None:
    with pytest.raises(ValueError, match="segment"):
        empty = np.zeros((0, 1))
        trajectory(np.zeros(3), Segments(np.zeros(0), empty, empty, empty, empty, empty))


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-5, 5), min_size=2, max_size=8),
    st.floats(0.5, 2.0),
    st.integers(0, 2**31),
)
def test_trajectory_is_the_weighted_average_of_the_definition(targets, shape, seed) -> None:
    rng = np.random.default_rng(seed)
    n = len(targets)
    centres = np.sort(rng.uniform(0, 2, n))
    seg = _segments(
        centres,
        targets,
        rng.uniform(0.1, 5, n),
        rng.uniform(2, 40, n),
        rng.uniform(2, 40, n),
        shape,
    )
    times = np.linspace(-0.2, 2.2, 50)
    dom = np.array(
        [
            dominance(times, c, a, th, ph, sh)
            for c, a, th, ph, sh in zip(
                centres,
                seg.alpha[:, 0],
                seg.theta[:, 0],
                seg.phi[:, 0],
                seg.shape[:, 0],
                strict=True,
            )
        ]
    )
    expected = (dom * np.asarray(targets)[:, None]).sum(0) / dom.sum(0)
    np.testing.assert_allclose(trajectory(times, seg)[:, 0], expected, rtol=1e-9, atol=1e-9)
    assert np.all(trajectory(times, seg) <= max(targets) + 1e-9)
