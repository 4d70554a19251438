"""C3D marker files through the ``c3d`` package (PyPI, MIT): read and write 3D points.

Points with a negative residual are invalid in C3D and become NaN here; units are taken as
millimetres (POINT:UNITS "mm", the C3D default; other units are converted).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import c3d
import numpy as np

from synthesis.mocap.markers import MarkerData

_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


def read_c3d(path: str | Path) -> MarkerData:
    """Read the 3D points of a C3D file."""
    with open(path, "rb") as handle, warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="No analog data found")
        reader = c3d.Reader(handle)
        labels = tuple(label.strip() for label in reader.point_labels)
        units_param = reader.get("POINT:UNITS")
        units = units_param.string_value.strip() if units_param is not None else "mm"
        rate = float(reader.point_rate)
        frames = [points.copy() for _, points, _ in reader.read_frames(copy=True)]
    stacked = np.array(frames, dtype=float)
    positions = stacked[:, :, :3] * _TO_MM.get(units, 1.0)
    positions[stacked[:, :, 3] < 0] = np.nan
    return MarkerData(rate, labels, positions)


def write_c3d(data: MarkerData, path: str | Path) -> None:
    """Write marker trajectories as a C3D file (float points, mm, no analog channels)."""
    writer = c3d.Writer(point_rate=float(data.frame_rate), analog_rate=0.0)
    writer.set_point_labels(list(data.labels))
    empty_analog = np.zeros((0, 0), dtype=np.float32)
    frames = []
    for frame in data.positions:
        points = np.zeros((len(data.labels), 5), dtype=np.float32)
        lost = np.isnan(frame).any(axis=1)
        points[:, :3] = np.where(lost[:, None], 0.0, frame)
        points[lost, 3] = -1.0
        frames.append((points, empty_analog))
    writer.add_frames(frames)
    with open(path, "wb") as handle, warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="No analog data found")
        writer.write(handle)
