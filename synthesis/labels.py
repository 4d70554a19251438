"""Time-aligned phoneme labels from files: Praat TextGrid, CSV and HTK label files.

These are what a forced aligner (NALIGN in the paper, Montreal Forced Aligner, HTK) writes.
Every reader returns ``synthesis.phones.Phone`` objects in time order, with the label text
unchanged except that empty intervals (silence in a TextGrid) become "sil"; map the symbols with
``synthesis.visemes``. Writers exist for round trips and for the corpus simulator.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

from praatio import textgrid
from praatio.utilities.constants import Interval

from synthesis.phones import Phone

SILENCE = "sil"
_TIER_NAMES = ("phones", "phone", "phonemes", "phoneme", "segments", "segment", "MAU")
_HTK_UNITS_PER_SECOND = 10_000_000  # HTK label times are in 100 ns units
_START = ("start", "begin", "tmin", "onset", "xmin")
_END = ("end", "stop", "tmax", "offset", "xmax")
_LABEL = ("label", "phone", "phoneme", "symbol", "text", "segment")


def read_textgrid(path: str | Path, tier: str | None = None) -> list[Phone]:
    """Read a TextGrid's phone tier: the named one, else one like 'phones', else the first."""
    grid = textgrid.openTextgrid(str(path), includeEmptyIntervals=True)
    interval_tiers = [
        name for name in grid.tierNames if isinstance(grid.getTier(name), textgrid.IntervalTier)
    ]
    if tier is None:
        lowered = {name.lower(): name for name in interval_tiers}
        named = [lowered[n.lower()] for n in _TIER_NAMES if n.lower() in lowered]
        if not named and not interval_tiers:
            raise ValueError(f"{path}: no interval tier")
        tier = named[0] if named else interval_tiers[0]
    elif tier not in interval_tiers:
        raise ValueError(f"{path}: no interval tier named {tier!r}; tiers: {interval_tiers}")
    entries = grid.getTier(tier).entries
    return [Phone(e.label.strip() or SILENCE, float(e.start), float(e.end)) for e in entries]


def write_textgrid(
    phones: Sequence[Phone],
    path: str | Path,
    *,
    tier: str = "phones",
    duration: float | None = None,
) -> None:
    """Write phones as one interval tier of a (long-format) TextGrid."""
    end = max(phones[-1].end, duration or 0.0)
    entries = [Interval(p.start, p.end, p.symbol) for p in phones if p.end > p.start]
    grid = textgrid.Textgrid()
    grid.addTier(textgrid.IntervalTier(tier, entries, 0.0, end))
    grid.save(str(path), format="long_textgrid", includeBlankSpaces=True)


def read_csv_labels(path: str | Path) -> list[Phone]:
    """Read start,end,label rows (seconds); a header row names the columns (e.g. MFA's
    Begin,End,Label,Type,Speaker, keeping only Type 'phones'), else the order is start,end,label.
    """
    with open(path, newline="", encoding="utf-8") as handle:
        rows = [row for row in csv.reader(handle) if row and any(cell.strip() for cell in row)]
    if not rows:
        return []
    header = [cell.strip().lower() for cell in rows[0]]
    if _is_number(rows[0][0]):
        columns, body, type_column = (0, 1, 2), rows, None
    else:
        columns = tuple(_find(header, names, path) for names in (_START, _END, _LABEL))
        body = rows[1:]
        type_column = header.index("type") if "type" in header else None
    phones = []
    for row in body:
        if type_column is not None and row[type_column].strip().lower() not in ("phones", "phone"):
            continue
        start, end, label = (row[i].strip() for i in columns)
        phones.append(Phone(label or SILENCE, float(start), float(end)))
    return sorted(phones, key=lambda p: p.start)


def write_csv_labels(phones: Sequence[Phone], path: str | Path) -> None:
    """Write phones as CSV with a start,end,label header (seconds)."""
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(["start", "end", "label"])
        writer.writerows([[f"{p.start:.6f}", f"{p.end:.6f}", p.symbol] for p in phones])


def read_htk_labels(path: str | Path) -> list[Phone]:
    """Read an HTK label file: 'start end label [score ...]' lines, times in 100 ns units.

    Only the first level of a multi-level file is read; '.' and '///' lines (MLF separators)
    are skipped.
    """
    phones = []
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        fields = line.split()
        if len(fields) < 3 or not (_is_number(fields[0]) and _is_number(fields[1])):
            continue
        start, end = (int(f) / _HTK_UNITS_PER_SECOND for f in fields[:2])
        phones.append(Phone(fields[2], start, end))
    return phones


def write_htk_labels(phones: Sequence[Phone], path: str | Path) -> None:
    """Write phones as an HTK label file (100 ns units)."""
    units = _HTK_UNITS_PER_SECOND
    lines = [f"{round(p.start * units)} {round(p.end * units)} {p.symbol}" for p in phones]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def read_labels(path: str | Path, tier: str | None = None) -> list[Phone]:
    """Read labels of any supported kind, chosen by suffix (.TextGrid, .csv, .lab/.htk/.rec)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".textgrid":
        return read_textgrid(path, tier)
    if suffix == ".csv":
        return read_csv_labels(path)
    if suffix in (".lab", ".htk", ".rec"):
        return read_htk_labels(path)
    raise ValueError(f"{path}: unknown label format {suffix!r} (.TextGrid, .csv, .lab)")


def write_labels(
    phones: Sequence[Phone], path: str | Path, *, duration: float | None = None
) -> None:
    """Write labels in the format the suffix names (.TextGrid, .csv, .lab)."""
    suffix = Path(path).suffix.lower()
    if suffix == ".textgrid":
        write_textgrid(phones, path, duration=duration)
    elif suffix == ".csv":
        write_csv_labels(phones, path)
    elif suffix in (".lab", ".htk", ".rec"):
        write_htk_labels(phones, path)
    else:
        raise ValueError(f"{path}: unknown label format {suffix!r} (.TextGrid, .csv, .lab)")


def _find(header: list[str], names: tuple[str, ...], path: str | Path) -> int:
    for name in names:
        if name in header:
            return header.index(name)
    raise ValueError(f"{path}: no column named one of {names} in the header {header}")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
