"""Qualisys Track Manager (QTM) TSV export of 3D marker trajectories: read and write.

The export starts with tab-separated header lines (NO_OF_FRAMES, NO_OF_CAMERAS, NO_OF_MARKERS,
FREQUENCY, NO_OF_ANALOG, ANALOG_FREQUENCY, DESCRIPTION, TIME_STAMP, DATA_INCLUDED 3D,
MARKER_NAMES ..., optionally TRAJECTORY_TYPES and EVENT lines); newer QTM versions then write a
column header ("Frame", "Time", "<marker> X", ...) and prefix each row with frame number and
time, older ones write only the X Y Z triples. Both are read. Lost markers are empty, NaN or
0 0 0 in the file and NaN here.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from synthesis.mocap.markers import MarkerData

_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|[-+]?nan|NaN")


def read_tsv(path: str | Path) -> MarkerData:
    """Read a QTM 3D TSV export."""
    lines = Path(path).read_text(encoding="utf-8-sig").splitlines()
    header: dict[str, list[str]] = {}
    row = 0
    while row < len(lines):
        fields = lines[row].rstrip("\r\n").split("\t")
        # Data start at the column row or the first row of numbers (an empty first cell is a
        # lost marker in old exports).
        if fields[0] in ("Frame", "") or _is_number(fields[0]):
            break
        header[fields[0].upper()] = fields[1:]
        row += 1
    if "MARKER_NAMES" not in header or "FREQUENCY" not in header:
        raise ValueError(f"{path}: not a QTM TSV export (no MARKER_NAMES or FREQUENCY line)")
    if header.get("DATA_INCLUDED", ["3D"])[0] != "3D":
        raise ValueError(f"{path}: only 3D marker exports are supported")
    labels = tuple(n for n in header["MARKER_NAMES"] if n)
    if row < len(lines) and lines[row].startswith("Frame"):
        row += 1
    data_lines = [line for line in lines[row:] if line.strip()]
    n_columns = 3 * len(labels)
    values = np.full((len(data_lines), n_columns), np.nan)
    for i, line in enumerate(data_lines):
        fields = line.rstrip("\r\n").split("\t")
        # Rows with frame number and time carry two leading columns.
        fields = fields[len(fields) - n_columns :] if len(fields) >= n_columns + 2 else fields
        values[i, : len(fields)] = [
            float(f) if f not in ("", "NaN", "nan") else np.nan for f in fields
        ]
    positions = values.reshape(len(data_lines), len(labels), 3)
    positions[np.all(positions == 0.0, axis=2)] = np.nan
    return MarkerData(float(header["FREQUENCY"][0]), labels, positions)


def write_tsv(data: MarkerData, path: str | Path, *, description: str = "--") -> None:
    """Write marker trajectories as a QTM 3D TSV export (new style, with Frame and Time)."""
    n_frames, n_markers, _ = data.positions.shape
    header = [
        ("NO_OF_FRAMES", str(n_frames)),
        ("NO_OF_CAMERAS", "4"),
        ("NO_OF_MARKERS", str(n_markers)),
        ("FREQUENCY", f"{data.frame_rate:g}"),
        ("NO_OF_ANALOG", "0"),
        ("ANALOG_FREQUENCY", "0"),
        ("DESCRIPTION", description),
        ("TIME_STAMP", "2000-01-01, 00:00:00.000\t0.000"),
        ("DATA_INCLUDED", "3D"),
        ("MARKER_NAMES", "\t".join(data.labels)),
        ("TRAJECTORY_TYPES", "\t".join("Measured" for _ in data.labels)),
    ]
    columns = ["Frame", "Time"] + [f"{m} {axis}" for m in data.labels for axis in "XYZ"]
    out = [f"{key}\t{value}" for key, value in header] + ["\t".join(columns)]
    flat = data.positions.reshape(n_frames, -1)
    for i in range(n_frames):
        cells = ["" if np.isnan(v) else f"{v:.3f}" for v in flat[i]]
        out.append("\t".join([str(i + 1), f"{i / data.frame_rate:.5f}", *cells]))
    Path(path).write_text("\n".join(out) + "\n", encoding="utf-8")


def _is_number(text: str) -> bool:
    return _NUMBER.fullmatch(text.strip()) is not None
