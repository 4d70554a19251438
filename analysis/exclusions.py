"""Apply the exclusion rules recorded in the export's ``excluded`` column, and count them."""

from __future__ import annotations

from typing import Any

import pandas as pd

from avlab_core.definition import Definition
from avlab_core.exclusions import evaluate
from avlab_core.exclusions import rules as rules_by_name

EVALUATED = "evaluated by the analysis on the tidy answers (the export has no excluded column)"


def judge_answers(
    answers: pd.DataFrame,
    definition: Definition | None,
    participants: pd.DataFrame | None = None,
) -> pd.DataFrame:
    """Return the answers with an ``excluded`` column, evaluating the rules if it is missing.

    An avlab export has the column (the app judged each answer with the same rules,
    ``avlab_core.exclusions``); answers converted from another tool may not, and then the
    definition's rules are evaluated here on the tidy answers, participant by participant
    (``participants``: the participants table, for rules that read it, e.g. the hearing check).
    The frame is marked (``attrs["excluded_evaluated"]``) so the exclusions table says so.
    """
    if "excluded" in answers.columns or definition is None or not definition.spec.exclusions:
        return answers
    by_participant: dict[str, dict] = {}
    if participants is not None and "participant" in participants.columns:
        by_participant = {str(r["participant"]): r for r in participants.to_dict("records")}
    excluded = pd.Series("", index=answers.index, dtype="object")
    for participant, rows in answers.groupby("participant", sort=False, observed=True):
        excluded.loc[rows.index] = evaluate(
            definition.spec.exclusions,
            rows.to_dict("records"),
            by_participant.get(str(participant), {}),
            definition,
        )
    judged = answers.assign(excluded=excluded)
    judged.attrs["excluded_evaluated"] = True
    return judged


def apply_exclusions(
    answers: pd.DataFrame,
    rules: list[str],
    *,
    excluded: str = "excluded",
    rows: pd.Series | None = None,
    columns: list[str] | None = None,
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
    rows : Series of bool, optional
        The answers to judge (default all); the others are neither kept nor counted.
    columns : list of str, optional
        The columns of ``kept`` (default all). With ``rows``, one copy of the answers is
        made, not two (a million answers: 55 MB each).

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
    judged = pd.Series(True, index=answers.index) if rows is None else rows
    columns = list(answers.columns) if columns is None else columns
    if excluded in answers.columns:
        reason = answers.loc[judged, excluded].fillna("").astype(str)
        counts = reason[reason != ""].value_counts()
        keep = judged.copy()
        keep[judged] = (reason == "").to_numpy()
        kept = answers.loc[keep, columns]
    else:
        counts = pd.Series(dtype="int64")
        kept = (
            answers
            if rows is None and len(columns) == answers.shape[1]
            else answers.loc[judged, columns]
        )
    names = list(dict.fromkeys([*rules, *counts.index.tolist()]))
    known = rules_by_name()
    rows = []
    for rule in names:
        evidence = known[rule].evidence if rule in known else ""
        if evidence.isidentifier() and evidence not in answers.columns:
            note = f"no {evidence} column in the export: nothing was excluded for this reason"
        elif answers.attrs.get("excluded_evaluated"):
            note = EVALUATED
        elif excluded not in answers.columns:
            note = "no excluded column in the export: nothing was excluded for this reason"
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


def answer_counts(
    judged: pd.DataFrame, *, unanswered: int = 0, practice: int = 0, excluded: str = "excluded"
) -> dict[str, Any]:
    """Count the answers a table used and those it left out, and why.

    The live tables count only the answers no rule excluded; without this, a matrix with
    n = 4 per column for 8 participants does not say that most answers were left out.

    Parameters
    ----------
    judged : DataFrame
        The answers.csv rows of the table's kind (catch trials included), with the
        ``excluded`` column (the rule an answer broke, ``catch_trial`` for catch trials).
    unanswered : int
        Rows of the kind whose time ran out (left out by the reader before ``judged``).
    practice : int
        Practice answers of the kind (practice.csv: never in a table).

    Returns
    -------
    dict
        ``answers`` (the rows of answers.csv: judged and unanswered), ``used``, ``left_out``,
        ``excluded`` (``[rule, count]`` pairs, most first, rules that excluded nothing
        omitted: a list, as JSON keeps a list's order and not always an object's),
        ``unanswered`` and ``practice``.

    Examples
    --------
    >>> df = pd.DataFrame({"excluded": ["", "catch_trial", "catch_failed_over", ""]})
    >>> counts = answer_counts(df, unanswered=1)
    >>> counts["used"], counts["left_out"], counts["excluded"]
    (2, 3, [['catch_trial', 1], ['catch_failed_over', 1]])
    """
    if excluded in judged.columns:
        reason = judged[excluded].astype(str).replace("nan", "")
        counts = reason[reason != ""].value_counts(sort=False)
        # Most first, ties in order of appearance: the order the line is read in.
        by_rule = sorted(
            ((str(rule), int(n)) for rule, n in counts.items() if n),
            key=lambda item: -item[1],
        )
        used = int((reason == "").sum())
    else:
        by_rule, used = [], len(judged)
    left_out = sum(n for _, n in by_rule) + unanswered
    return {
        "answers": used + left_out,
        "used": used,
        "left_out": left_out,
        "excluded": [[rule, n] for rule, n in by_rule],
        "unanswered": unanswered,
        "practice": practice,
    }
