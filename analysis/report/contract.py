"""The three tables of DESIGN.md's analysis output contract: names, headers, captions."""

from __future__ import annotations

from analysis import confusion

# Always written, empty with this header when they cannot be computed (yet).
CONTRACT = {
    "confusion": list(confusion.CONFUSION_COLUMNS),
    "confusion_by_context": ["context", *confusion.CONFUSION_COLUMNS],
    "preference": ["pair", "condition", "count", "n", "percent"],
}
CONTRACT_CAPTIONS = {
    "confusion": "Confusion matrix (long form)",
    "confusion_by_context": "Confusion matrix per context (long form)",
    "preference": "Preference per pair and condition",
}
