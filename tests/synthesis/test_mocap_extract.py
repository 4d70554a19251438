"""FAP extraction: the simulator's marker files (TSV and C3D) read back to the FAPs it performed."""

import numpy as np
import pytest

from synthesis.fap import FAP_NAMES, MEASURED_FAPS, FapTracks
from synthesis.mocap.c3d_io import read_c3d, write_c3d
from synthesis.mocap.extract import extract_faps, fill_gaps, neutral_face
from synthesis.mocap.headframe import rotation_from_angles
from synthesis.mocap.markers import (
    MARKERS,
    MarkerData,
    displacement_matrix,
    fapu_of,
    neutral_positions,
)
from synthesis.mocap.qualisys import read_tsv, write_tsv
from synthesis.simulator import SimulationSettings, faps_to_markers, simulate_faps, simulate_phones


def test_fapu_of_the_built_in_face() -> None:
    fapu = fapu_of(dict(zip(MARKERS, neutral_positions(), strict=True)))
    assert (fapu.MNS, fapu.MW, fapu.ENS, fapu.ES, fapu.IRISD) == pytest.approx(
        (26, 50, 35, 60, 10), abs=0.06
    )


def test_every_measured_fap_moves_some_marker() -> None:
    matrix = displacement_matrix(fapu_of(dict(zip(MARKERS, neutral_positions(), strict=True))))
    assert np.linalg.matrix_rank(matrix) == len(MEASURED_FAPS)


def test_fill_gaps_interpolates_and_holds_ends() -> None:
    track = np.array([np.nan, 1.0, np.nan, 3.0, np.nan]).reshape(5, 1, 1).repeat(3, axis=2)
    np.testing.assert_allclose(fill_gaps(track)[:, 0, 0], [1, 1, 2, 3, 3])


@pytest.mark.parametrize(
    ("write", "read", "suffix"), [(write_tsv, read_tsv, ".tsv"), (write_c3d, read_c3d, ".c3d")]
)
def test_files_read_back_to_the_performed_faps(tmp_path, write, read, suffix: str) -> None:
    rng = np.random.default_rng(7)
    settings = SimulationSettings(marker_noise=0.0)
    rest = FapTracks(60.0, FAP_NAMES, np.zeros((30, len(FAP_NAMES))))
    neutral_markers, _ = faps_to_markers(rest, rng, settings, still=True)
    write(neutral_markers, tmp_path / f"neutral{suffix}")
    phones = simulate_phones(rng, words=(2, 3))
    _, performed = simulate_faps("surprise", phones, rng, settings)
    markers, angles = faps_to_markers(performed, rng, settings)
    write(markers, tmp_path / f"take{suffix}")
    neutral = neutral_face(read(tmp_path / f"neutral{suffix}"))
    got = extract_faps(read(tmp_path / f"take{suffix}"), neutral, emotion="surprise")
    assert got.faps.names == MEASURED_FAPS
    # TSV keeps 0.001 mm, C3D float32: both far below one FAP unit (0.01-0.06 mm).
    np.testing.assert_allclose(got.faps.values, performed.select(MEASURED_FAPS).values, atol=1.0)
    np.testing.assert_allclose(got.head_rotation, angles, atol=1e-4)


def test_head_motion_does_not_leak_into_the_faps() -> None:
    """A still face on a moving head gives FAPs of zero (up to marker noise)."""
    rng = np.random.default_rng(8)
    settings = SimulationSettings(marker_noise=0.05, head_rotation_deg=(8.0, 10.0, 4.0))
    rest = FapTracks(60.0, FAP_NAMES, np.zeros((200, len(FAP_NAMES))))
    neutral = neutral_face(faps_to_markers(rest, rng, settings, still=True)[0])
    got = extract_faps(faps_to_markers(rest, rng, settings)[0], neutral, emotion="neutral")
    assert np.sqrt(np.mean(got.faps.values**2)) < 10.0
    assert np.abs(got.faps.values.mean(axis=0)).max() < 3.0


def test_known_rigid_motion_is_reported_as_head_rotation_and_translation() -> None:
    """Lab = head coordinates (y up): a moved still face gives back the motion, FAPs of zero."""
    rest = neutral_positions()
    angles = np.array([[0.0, 0.0, 0.0], [0.05, -0.1, 0.02], [-0.08, 0.12, 0.0]])
    shift = np.array([[0.0, 0.0, 0.0], [3.0, -2.0, 1.0], [0.0, 4.0, -5.0]])
    moved = np.einsum("fij,mj->fmi", rotation_from_angles(angles), rest) + shift[:, None, :]
    neutral = neutral_face(MarkerData(60.0, MARKERS, rest[None]), lab_up=(0.0, 1.0, 0.0))
    got = extract_faps(MarkerData(60.0, MARKERS, moved), neutral, emotion="neutral")
    np.testing.assert_allclose(got.head_rotation, angles, atol=1e-9)
    np.testing.assert_allclose(got.head_translation, shift, atol=1e-9)
    np.testing.assert_allclose(got.faps.values, 0.0, atol=1e-6)
