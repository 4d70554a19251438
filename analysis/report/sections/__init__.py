"""The sections of report.html, one module per topic, in the order they appear.

Each module has ``write(writer, inputs)``: it computes its tables and figures through the
writer, writes "not computed: reason" for what the answers so far cannot support, and
``writer.left_out`` (with the reason) for what the design cannot support.
"""

from __future__ import annotations

from analysis.report.sections import (
    channels,
    confusion,
    context_bias,
    dominance,
    levels,
    models,
    preference,
    questionnaire,
    recognition,
    sample,
)

SECTIONS = (
    sample,
    confusion,
    levels,
    context_bias,
    channels,
    dominance,
    recognition,
    models,
    preference,
    questionnaire,
)

__all__ = ["SECTIONS"]
