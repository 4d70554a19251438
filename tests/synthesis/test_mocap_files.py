"""Marker files: Qualisys TSV and C3D written and read back; older TSV exports read too."""

import numpy as np
import pytest

from synthesis.mocap.c3d_io import read_c3d, write_c3d
from synthesis.mocap.markers import MARKERS, MarkerData, neutral_positions
from synthesis.mocap.qualisys import read_tsv, write_tsv


def _data() -> MarkerData:
    rng = np.random.default_rng(4)
    positions = neutral_positions()[None] + rng.normal(size=(12, len(MARKERS), 3))
    positions[3, 5] = np.nan  # a lost marker
    return MarkerData(60.0, MARKERS, positions)


@pytest.mark.parametrize(
    ("write", "read", "tolerance"), [(write_tsv, read_tsv, 5e-4), (write_c3d, read_c3d, 1e-4)]
)
def test_round_trip(tmp_path, write, read, tolerance: float) -> None:
    data = _data()
    path = tmp_path / "take"
    write(data, path)
    got = read(path)
    assert got.frame_rate == 60.0
    assert got.labels == MARKERS
    assert np.isnan(got.positions[3, 5]).all()
    np.testing.assert_allclose(got.positions, data.positions, atol=tolerance)


def test_old_style_tsv_without_frame_and_time_columns(tmp_path) -> None:
    path = tmp_path / "old.tsv"
    path.write_text(
        "NO_OF_FRAMES\t2\nNO_OF_CAMERAS\t4\nNO_OF_MARKERS\t2\nFREQUENCY\t100\nNO_OF_ANALOG\t0\n"
        "ANALOG_FREQUENCY\t0\nDESCRIPTION\t--\nTIME_STAMP\t2004-01-01, 10:00\t0.0\n"
        "DATA_INCLUDED\t3D\nMARKER_NAMES\ta\tb\n"
        "1.0\t2.0\t3.0\t0.000\t0.000\t0.000\n4.0\t5.0\t6.0\t7.0\t8.0\t9.0\n"
    )
    got = read_tsv(path)
    assert got.frame_rate == 100.0 and got.labels == ("a", "b")
    assert np.isnan(got.positions[0, 1]).all()  # 0 0 0 means lost in QTM exports
    np.testing.assert_allclose(got.positions[1].ravel(), np.arange(4.0, 10.0))


def test_not_a_tsv_export(tmp_path) -> None:
    path = tmp_path / "x.tsv"
    path.write_text("a\tb\n1\t2\n")
    with pytest.raises(ValueError, match="not a QTM TSV"):
        read_tsv(path)
