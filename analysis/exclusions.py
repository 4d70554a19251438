"""Apply the exclusion rules recorded in the export's ``excluded`` column, and count them."""

from __future__ import annotations

import pandas as pd

PLAYBACK_EVIDENCE = {
    "target_not_played_to_end": "played_to_end",
    "autoplay_blocked": "autoplay_blocked",
    "stalls_over": "stalls",
    "onset_lag_over": "onset_lag_ms",
}


def apply_exclusions(
    answers: pd.DataFrame, rules: list[str], *, excluded: str = "excluded"
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Drop answers whose ``excluded`` column names a rule, and count them per rule.

    Parameters
    ----------
    answers : DataFrame
        Tidy answers.
    rules : list of str
        The definition's exclusion rule names (reported even when they excluded nothing).
    excluded : str
        Column with the rule that excluded the row, empty when kept.

    Returns
    -------
    kept : DataFrame
        The answers not excluded.
    summary : DataFrame
        Columns ``rule``, ``excluded``, ``evidence_column``, ``note``: one row per rule
        (definition rules first, then any other rule found in the data).

    Examples
    --------
    >>> df = pd.DataFrame({"excluded": ["", "autoplay_blocked"]})
    >>> kept, summary = apply_exclusions(df, ["autoplay_blocked"])
    >>> len(kept), int(summary.loc[0, "excluded"])
    (1, 1)
    """
    if excluded in answers.columns:
        reason = answers[excluded].fillna("").astype(str)
        counts = reason[reason != ""].value_counts()
        kept = answers.loc[reason == ""]
    else:
        counts = pd.Series(dtype="int64")
        kept = answers
    names = list(dict.fromkeys([*rules, *counts.index.tolist()]))
    rows = []
    for rule in names:
        evidence = PLAYBACK_EVIDENCE.get(rule, "")
        if excluded not in answers.columns:
            note = "no excluded column in the export: nothing was excluded for this reason"
        elif evidence and evidence not in answers.columns:
            note = f"no {evidence} column in the export: nothing was excluded for this reason"
        elif rule not in rules:
            note = "rule found in the data but not declared in the definition"
        else:
            note = ""
        rows.append(
            {
                "rule": rule,
                "excluded": int(counts.get(rule, 0)),
                "evidence_column": evidence,
                "note": note,
            }
        )
    summary = pd.DataFrame(rows, columns=["rule", "excluded", "evidence_column", "note"])
    return kept, summary
