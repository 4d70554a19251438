"""The export contract between the app (which writes an export) and the analysis (which reads it).

Column names and their order, defined once; ``app.export`` writes them and ``analysis.io``
reads them by name. DESIGN.md describes each column; a change here is a change of that contract.
"""

from __future__ import annotations

from collections.abc import Sequence

# answers.csv: these leading columns, then one column per declared factor, then the playback
# log, then the pairwise columns (empty on rows of other kinds).
ANSWER_COLUMNS = (
    "experiment",
    "participant",
    "block",
    "kind",
    "trial",
    "position",
    "response",
    "rt_ms",
    "replays",
    "presented_at",
    "answered_at",
)
PLAYBACK_COLUMNS = ("onset_lag_ms", "played_to_end", "stalls", "autoplay_blocked", "excluded")
PAIRWISE_COLUMNS = ("pair", "first", "chosen", "chosen_condition")
# Columns whose values are numbers (read as such by the analysis).
NUMERIC_COLUMNS = ("position", "rt_ms", "replays", "onset_lag_ms", "stalls")
# The kinds of row answers.csv can hold (a kind's name is the block kind's).
ANSWER_KINDS = ("forced_choice", "pairwise", "question")

# participants.csv: ``participant``, the demographic answers by question id, then these.
PARTICIPANT_TAIL = ("started_at", "completed_at", "status", "list")
# Who recruited the participant and under which ids, whether it was a pilot, which version of
# the definition they ran (DESIGN.md, participants.csv); after PARTICIPANT_TAIL.
RECRUITMENT_COLUMNS = (
    "recruitment",
    "external_id",
    "study_id",
    "session_id",
    "pilot",
    "definition_version",
)
# Statuses that count as a completed session (other tools' exports spell it differently).
COMPLETED_STATUSES = frozenset({"completed", "complete", "finished", "done"})

# Client events the browser reports outside answers (the events of events.csv).
EVENT_KINDS = (
    "media_error",
    "media_retry",
    "autoplay_blocked",
    "visibility",
    "offline",
    "online",
    "resumed",
)


def answer_columns(factor_names: Sequence[str]) -> list[str]:
    """Return the header of answers.csv for a study with these factors, in contract order."""
    return [*ANSWER_COLUMNS, *factor_names, *PLAYBACK_COLUMNS, *PAIRWISE_COLUMNS]


def participant_columns(demographic_ids: Sequence[str]) -> list[str]:
    """Return the header of participants.csv for a study with these demographic questions."""
    return ["participant", *demographic_ids, *PARTICIPANT_TAIL, *RECRUITMENT_COLUMNS]
