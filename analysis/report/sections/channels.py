"""One channel neutral, the other varying: the paper's Figures 5 and 6."""

from __future__ import annotations

from analysis import confusion, plots
from analysis.report.inputs import Inputs
from analysis.report.writer import Writer, drawn
from analysis.support import neutral_level

HEADING = "Channel-specific recognition"
# (fixed channel, table and figure name, title, the paper's figure)
VIEWS = (
    ("audio", "channel_neutral_voice", "Neutral voice, varying face", "5"),
    ("visual", "channel_neutral_face", "Neutral face, varying voice", "6"),
)


def write(writer: Writer, inp: Inputs) -> None:
    """Write the stimuli with a neutral voice (Figure 5) and with a neutral face (Figure 6)."""
    if inp.cm is None:
        return
    if not inp.support.supports("neutral_channel"):
        writer.left_out(HEADING, "Figures 5 and 6", inp.support.left_out["neutral_channel"])
        return
    writer.text(
        HEADING,
        "Stimuli with one channel neutral: the responses show what the other channel "
        "conveys alone (black edges: the response matching the varying channel).",
    )
    for fixed, name, title, figure in VIEWS:
        neutral = neutral_level(inp.channel_levels(fixed))
        rec = confusion.channel_recognition(inp.cm, fixed=fixed, level=neutral)
        writer.table(name, rec, f"{title} ({fixed} = {neutral})")
        writer.figure(
            name,
            lambda rec=rec, title=title: drawn(
                (7, 4), plots.plot_channel_recognition, rec, title=title, colors=inp.colors
            ),
            f"Figure {figure}: {title.lower()}: responses per {title.split()[-1]} level.",
        )
