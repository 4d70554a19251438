"""The export contract between the app (which writes an export) and the analysis (which reads it).

Column names and their order, defined once; ``app.export`` writes them and ``analysis.io``
reads them by name. DESIGN.md describes each column; a change here is a change of that contract.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

# ``catch`` and ``correct``: the columns of trials with an expected answer (catch trials,
# hearing-check trials, practice with feedback).
from avlab_core.kinds.base import CHECK_COLUMNS
from avlab_core.kinds.registry import KINDS

# answers.csv: these leading columns, then one column per declared factor, then the playback
# log, then the columns of each kind the study uses (``Kind.export_columns``; empty on rows of
# other kinds). Rows are written and read by column name, never by position.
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
# After the playback log: how often the target began to play before the answer, whether the
# trial was interrupted (a reload or resume, the page hidden, an overlay over it) and how many
# milliseconds of it were paused (hidden, overlay, stalled media: left out of rt_ms).
INTERRUPTION_COLUMNS = ("exposures", "interrupted", "paused_ms")
# Written in studies with a time limit: true when the time ran out (an empty response that is
# a non-response, not an error).
TIMED_COLUMNS = ("timed_out",)
# Written in studies with an adaptive block: the level presented (the SNR in dB), which
# interleaved staircase (1, 2...), whether this trial reversed it (true/false); empty on rows
# of other blocks.
ADAPTIVE_COLUMNS = ("level", "staircase", "reversal")
# thresholds.csv (adaptive studies): one row per participant x adaptive block x staircase;
# ``threshold`` is the mean of the last ``threshold_from_last`` reversal levels (empty while
# the staircase has fewer reversals).
THRESHOLD_COLUMNS = ("participant", "block", "staircase", "threshold", "reversals", "trials")
# Columns whose values are numbers (read as such by the analysis).
NUMERIC_COLUMNS = (
    "position",
    "rt_ms",
    "replays",
    "onset_lag_ms",
    "stalls",
    "exposures",
    "paused_ms",
    "level",
    "staircase",
)
# The kinds of row answers.csv can hold: every registered kind.
ANSWER_KINDS = tuple(KINDS)
# Kinds whose rows are checks of the participant, not data of the study: the analysis skips them.
CHECK_KINDS = tuple(k.name for k in KINDS.values() if k.checks_participant)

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
# After the tail: the hearing check's result (``pass``, ``fail``, or empty).
HEARING_COLUMNS = ("hearing_check",)
# Last: ``true`` for a session that started, has not ended and was inactive for the study's
# abandonment time when the export was written (the study's setting keeps such sessions,
# flagged, or leaves them out of the export).
INCOMPLETE_COLUMNS = ("abandoned",)
# Statuses that count as a completed session (other tools' exports spell it differently).
COMPLETED_STATUSES = frozenset({"completed", "complete", "finished", "done"})

# Client events the browser reports outside answers (the events of events.csv).
EVENT_KINDS = (
    "reload",  # the page was loaded again while the session was under way
    "back",  # the participant came back with the browser's Back/Forward buttons
    "resumed",  # the runner resumed a session with answers already stored
    "visibility",  # the tab was hidden or shown again (detail.state)
    "fullscreen_exit",
    "second_tab",  # this tab refused to run because another tab has the session
    "offline",
    "online",
    "media_error",
    "media_retry",
    "autoplay_blocked",
    "partial_play",  # a trial's target began to play on an earlier page load, unanswered
    "break",  # a pause screen between trials (detail.seconds)
    "requirements_not_met",  # detail.failed: which requirement the device did not meet
    "connection_speed",  # the download measured before the first trial (detail.mbps...)
    # The clips' area sized to requirements.viewing_distance.video_width_deg (detail.px,
    # room_px: the page's width for it, fits: false when it had to be narrower).
    "video_size",
)
# Events of events.csv the server writes itself (a browser may not post them): the measures
# of the viewing-distance estimate (detail.card_width_px, blind_spot_px...), kept beside the
# estimate it stored.
SERVER_EVENT_KINDS = ("viewing_distance",)
# events.csv: one row per client event, in the order they happened.
EVENT_COLUMNS = ("participant", "at", "kind", "block", "trial", "detail")
# participants.csv, in a study with ``requirements.viewing_distance``: the estimate, after
# HEARING_COLUMNS (``viewing_distance_cm`` empty with method ``card``).
VIEWING_COLUMNS = ("px_per_mm", "viewing_distance_cm")
# playback.csv: one row per clip an answer's trial played (context clips, the target, each
# pairwise side, each discrimination interval), by participant, then seq, then playing order
# (``avlab_core.playback``); ``role`` says which clip of the trial it was, ``play`` which
# playing (1 the first, 2, 3... the replays the participant asked for).
PLAYBACK_CLIP_COLUMNS = (
    "participant",
    "block",
    "trial",
    "seq",
    "clip",
    "role",
    "play",
    "onset_lag_ms",
    "stalls",
    "stalled_ms",
    "played_to_end",
    "error",
)


__all__ = ["CHECK_COLUMNS"]


def answer_columns(
    factor_names: Sequence[str],
    kinds: Iterable[str] = (),
    *,
    timed: bool = False,
    adaptive: bool = False,
) -> list[str]:
    """Return the header of answers.csv for a study with these factors and kinds.

    ``timed_out`` follows the playback log in a study with a time limit (``timed``), then
    ``level``, ``staircase``, ``reversal`` in a study with an adaptive block (which also has
    ``correct``: how its track scored each answer); each
    kind's own columns come next, in registry order, once each (two kinds may share a column),
    and only for the kinds the study uses; ``catch`` and ``correct`` come last where a kind
    used has expected answers.
    """
    own: dict[str, None] = {}
    used = [kind for name, kind in KINDS.items() if name in set(kinds)]
    for kind in used:
        own.update(dict.fromkeys(kind.export_columns))
    if any(kind.expected_answers for kind in used):
        own.update(dict.fromkeys(CHECK_COLUMNS))
    if adaptive:
        own.setdefault("correct")  # every adaptive answer is scored, whatever its kind
    timing = TIMED_COLUMNS if timed else ()
    levels = ADAPTIVE_COLUMNS if adaptive else ()
    return [
        *ANSWER_COLUMNS,
        *factor_names,
        *PLAYBACK_COLUMNS,
        *INTERRUPTION_COLUMNS,
        *timing,
        *levels,
        *own,
    ]


def participant_columns(demographic_ids: Sequence[str], *, viewing: bool = False) -> list[str]:
    """Return the header of participants.csv for a study with these demographic questions;
    ``viewing``: the study asks for the viewing-distance estimate (VIEWING_COLUMNS)."""
    return [
        "participant",
        *demographic_ids,
        *PARTICIPANT_TAIL,
        *RECRUITMENT_COLUMNS,
        *HEARING_COLUMNS,
        *(VIEWING_COLUMNS if viewing else ()),
        *INCOMPLETE_COLUMNS,
    ]
