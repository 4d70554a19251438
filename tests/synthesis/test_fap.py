"""The FAP set, face-size units and track container."""

import numpy as np
import pytest

from synthesis.fap import (
    FAP_NAMES,
    FAPU_OF,
    MEASURED_FAPS,
    FapTracks,
    Fapu,
    lip_aperture,
)


def test_names_follow_the_contract_order() -> None:
    assert FAP_NAMES[0] == "open_jaw"
    assert FAP_NAMES[-1] == "raise_nose"
    assert len(FAP_NAMES) == 23
    assert set(FAPU_OF) == set(FAP_NAMES)
    assert "raise_tongue_tip" not in MEASURED_FAPS


def test_fapu_scale_is_distance_over_1024() -> None:
    fapu = Fapu(MNS=30.72, MW=51.2, ENS=40.96, ES=61.44, IRISD=10.24)
    scale = fapu.scale(("open_jaw", "stretch_l_cornerlip", "squeeze_l_eyebrow", "close_t_l_eyelid"))
    np.testing.assert_allclose(scale, [0.03, 0.05, 0.06, 0.01])


def test_tracks_times_duration_and_selection() -> None:
    values = np.arange(3 * len(FAP_NAMES), dtype=float).reshape(3, -1)
    tracks = FapTracks(50.0, FAP_NAMES, values, "sad")
    np.testing.assert_allclose(tracks.times, [0.0, 0.02, 0.04])
    assert tracks.duration == pytest.approx(0.04)
    np.testing.assert_array_equal(tracks.track("raise_nose"), values[:, -1])
    assert tracks.select(("raise_nose", "open_jaw")).values[0].tolist() == [22.0, 0.0]


def test_tracks_reject_the_wrong_shape() -> None:
    with pytest.raises(ValueError, match="shape"):
        FapTracks(60.0, FAP_NAMES, np.zeros((4, 3)))


def test_lip_aperture_rides_the_lower_lip_on_the_jaw() -> None:
    values = np.zeros((3, len(FAP_NAMES)))
    jaw, upper, lower = (
        FAP_NAMES.index(n) for n in ("open_jaw", "lower_t_midlip", "raise_b_midlip")
    )
    values[0, jaw] = 200.0  # open
    values[1, [jaw, upper, lower]] = (200.0, 50.0, 100.0)  # jaw open, lips nearly meet
    values[2, [jaw, upper, lower]] = (40.0, 60.0, 80.0)  # compressed: closed
    np.testing.assert_allclose(lip_aperture(FapTracks(60.0, FAP_NAMES, values)), [200, 50, 0])
