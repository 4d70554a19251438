"""Label readers: TextGrid, CSV (plain and MFA-style) and HTK files, and their round trips."""

import pytest

from synthesis.labels import (
    read_csv_labels,
    read_htk_labels,
    read_labels,
    read_textgrid,
    write_labels,
)
from synthesis.phones import Phone

PHONES = [
    Phone("_", 0.0, 0.25),
    Phone("l", 0.25, 0.31),
    Phone("'I", 0.31, 0.4),
    Phone("N", 0.4, 0.5),
]


@pytest.mark.parametrize("suffix", [".TextGrid", ".csv", ".lab"])
def test_round_trip(tmp_path, suffix: str) -> None:
    path = tmp_path / f"s{suffix}"
    write_labels(PHONES, path)
    got = read_labels(path)
    assert [p.symbol for p in got] == [p.symbol for p in PHONES]
    for a, b in zip(got, PHONES, strict=True):
        assert a.start == pytest.approx(b.start, abs=1e-6)
        assert a.end == pytest.approx(b.end, abs=1e-6)


PRAAT_PHONES = [(0, 0.2, ""), (0.2, 0.5, "j"), (0.5, 1, "ɑː")]


def _praat_textgrid(tiers: dict[str, list[tuple[float, float, str]]]) -> str:
    """Return a long-format TextGrid as Praat writes it."""
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", "xmin = 0", "xmax = 1"]
    lines += ["tiers? <exists>", f"size = {len(tiers)}", "item []:"]
    for i, (name, intervals) in enumerate(tiers.items(), start=1):
        lines += [f"    item [{i}]:", '        class = "IntervalTier"', f'        name = "{name}"']
        lines += [
            "        xmin = 0",
            "        xmax = 1",
            f"        intervals: size = {len(intervals)}",
        ]
        for k, (start, end, text) in enumerate(intervals, start=1):
            lines += [f"        intervals [{k}]:", f"            xmin = {start}"]
            lines += [f"            xmax = {end}", f'            text = "{text}"']
    return "\n".join(lines) + "\n"


def test_textgrid_picks_the_phone_tier_and_names_empty_intervals(tmp_path) -> None:
    path = tmp_path / "two.TextGrid"
    path.write_text(_praat_textgrid({"words": [(0, 1, "ja")], "phones": PRAAT_PHONES}))
    got = read_textgrid(path)
    assert [p.symbol for p in got] == ["sil", "j", "ɑː"]
    assert read_textgrid(path, tier="words")[0].symbol == "ja"
    with pytest.raises(ValueError, match="no interval tier named"):
        read_textgrid(path, tier="syllables")


def test_textgrid_longer_than_its_phones_ends_in_silence(tmp_path) -> None:
    path = tmp_path / "s.TextGrid"
    write_labels(PHONES, path, duration=0.6)
    assert read_labels(path)[-1] == Phone("sil", 0.5, 0.6)


def test_mfa_style_csv_keeps_only_phones(tmp_path) -> None:
    path = tmp_path / "mfa.csv"
    path.write_text(
        "Begin,End,Label,Type,Speaker\n0.0,0.4,hello,words,s1\n0.0,0.1,HH,phones,s1\n"
        "0.1,0.2,AH0,phones,s1\n"
    )
    assert [(p.symbol, p.end) for p in read_csv_labels(path)] == [("HH", 0.1), ("AH0", 0.2)]


def test_headerless_csv_and_htk_units(tmp_path) -> None:
    csv_path = tmp_path / "plain.csv"
    csv_path.write_text("0.0,0.5,a\n0.5,0.75,b\n")
    assert [p.end for p in read_csv_labels(csv_path)] == [0.5, 0.75]
    htk = tmp_path / "x.lab"
    htk.write_text("0 2500000 sil -12.5\n2500000 3100000 l\n.\n")
    got = read_htk_labels(htk)
    assert [(p.symbol, p.start, p.end) for p in got] == [("sil", 0.0, 0.25), ("l", 0.25, 0.31)]


def test_unknown_suffix_is_refused(tmp_path) -> None:
    with pytest.raises(ValueError, match="unknown label format"):
        read_labels(tmp_path / "x.json")
