"""Participants and exclusions: the sample as a methods section reports it."""

from __future__ import annotations

from analysis import survey
from analysis.report.inputs import Inputs
from analysis.report.writer import Writer


def write(writer: Writer, inp: Inputs) -> None:
    """Write the participant summary and the exclusions per rule."""
    inp.say("participants and exclusions")
    writer.text(
        "Participants and exclusions",
        "The sample as a methods section reports it, counted over the participants "
        "whose answers are analysed.",
    )
    writer.table(
        "participants_summary",
        lambda: survey.participant_summary(inp.study.participants, inp.kept),
        "Participants",
    )
    if inp.excluded.empty:
        writer.text(None, "The definition names no exclusion rules: no answer was dropped.")
        writer.table("exclusions", inp.excluded, "Exclusions per rule", show=False)
        return
    writer.text(
        None,
        "Answers are dropped when the export's excluded column names a rule; rules "
        "whose evidence column is absent from the export excluded nothing.",
    )
    writer.table("exclusions", inp.excluded, "Exclusions per rule")
