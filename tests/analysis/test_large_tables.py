"""Tables written a chunk of rows at a time, exclusions copied once: the same output as before."""

from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.exclusions import apply_exclusions
from analysis.tables import format_frame, to_latex, to_markdown


def test_markdown_and_latex_across_chunks_are_every_row_formatted():
    rng = np.random.default_rng(5)
    n = 25_001  # three chunks of 10,000 rows, the last of one
    df = pd.DataFrame(
        {
            "participant": [f"p{i:05d}" for i in range(n)],
            "n": rng.integers(1, 9, n),
            "D": rng.normal(size=n),
            "p": rng.random(n),
        }
    )
    shown = format_frame(df)
    md = to_markdown(df).splitlines()
    assert len(md) == n + 2
    for i in (0, 9_999, 10_000, 20_000, n - 1):
        assert md[i + 2] == "| " + " | ".join(shown.iloc[i]) + " |"
    tex = to_latex(df, caption="c", label="tab:x").splitlines()
    rows = [
        line for line in tex if line[:1] == "p" and line[1:2].isdigit() and line.endswith(r" \\")
    ]
    assert len(rows) == n
    assert rows[10_000] == " & ".join(shown.iloc[10_000]) + r" \\"


def test_exclusions_of_some_rows_and_columns_are_the_two_step_result():
    df = pd.DataFrame(
        {
            "participant": ["a", "a", "b", "b", "c"],
            "kind": ["forced_choice", "catch", "forced_choice", "forced_choice", "catch"],
            "excluded": ["", "", "too_fast", "", "too_fast"],
            "presented_at": pd.to_datetime(["2026-01-01"] * 5),
        }
    )
    rows = df["kind"] != "catch"
    columns = ["participant", "kind", "excluded"]
    kept, summary = apply_exclusions(df, ["too_fast"], rows=rows, columns=columns)
    kept_before, summary_before = apply_exclusions(df.loc[rows, columns], ["too_fast"])
    pd.testing.assert_frame_equal(kept, kept_before)
    pd.testing.assert_frame_equal(summary, summary_before)
    assert list(kept["participant"]) == ["a", "b"] and summary.loc[0, "excluded"] == 1
