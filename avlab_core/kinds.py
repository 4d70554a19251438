"""Trial kinds, each one declaration: what it shows, records, validates, exports, simulates.

One class per kind, with the same name in the YAML (``block_kind``), here, in
``static/js/kinds/<kind>.js`` (which exports ``name`` and is registered under it in
``static/js/runner.js``), in the database (``presentation.kind``) and in the export's ``kind``
column; ``tests/unit/test_kind_parity.py`` checks that both sides list the same kinds. A kind
declares:

- ``show``: the trial as the browser gets it (clip URLs, sides; never ids or levels);
- ``records``: the answer fields its JS module sends;
- ``normalise``: the check of an answer, returning it as stored;
- ``export_fields``: its extra answers.csv columns;
- ``simulate``: an answer a participant could give.

Every "which kind is this" question in app code goes through ``kind_of(name)``.
Pure: no Flask, no database.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from avlab_core import hearing
from avlab_core.definition import (
    ForcedChoiceBlock,
    HeadphoneCheckBlock,
    PairwiseBlock,
    Question,
    QuestionnaireBlock,
    Stimulus,
    Trial,
)

MAX_TEXT_ANSWER = 5000


class AnswerInvalid(ValueError):
    """An answer that does not fit its trial; the message says why.

    ``key`` and ``values`` name the problem for translation (``problem.*`` in the app's
    catalogues), so that a page can say it in the study's language with the question's text.
    """

    def __init__(self, message: str, key: str = "", **values: Any) -> None:
        super().__init__(message)
        self.key = key
        self.values = values


@dataclass(frozen=True)
class Context:
    """What a kind needs to judge an answer: the trial, its block and the stored plan item."""

    trial: Trial
    block: ForcedChoiceBlock | PairwiseBlock | QuestionnaireBlock | HeadphoneCheckBlock
    first: str | None = None  # pairwise: the stimulus shown first


# The answer fields every kind's JS module sends (the body of POST /api/answers).
COMMON_RECORDS = ("response", "rt_ms", "replays", "timed_out", "presented_at", "answered_at")
PLAYBACK_RECORDS = ("playback", "exposures", "interrupted")

# Given by the app: clip ids -> the browser's clip documents (URLs), the last marked target.
ClipSequence = Callable[[list[str]], list[dict[str, Any]]]


def ab_sides(trial: Trial, first: str | None) -> tuple[Stimulus, Stimulus]:
    """Return a pair's stimuli as (A, B): A is the one shown first, B the other.

    The one A/B function: storing (``A``/``B`` -> stimulus id), showing (the runner's sides)
    and exporting (``first``) all use it. An unknown ``first`` falls back to definition order.
    """
    a, b = trial.stimuli
    return (b, a) if first == b.id else (a, b)


class Kind:
    """Base of the kinds; subclasses set ``name`` and implement what they need."""

    name: ClassVar[str]
    block_kind: ClassVar[str]  # the YAML block kind whose items are of this kind
    plays_media: ClassVar[bool] = True  # False: no playback log is kept for its answers
    records: ClassVar[tuple[str, ...]] = COMMON_RECORDS + PLAYBACK_RECORDS

    def show(self, ctx: Context, sequence: ClipSequence) -> dict[str, Any]:
        """Return what the browser needs to present this trial (added to the item document)."""
        return {"clips": sequence([*ctx.trial.context, ctx.trial.target or ""])}

    def normalise(self, ctx: Context, response: Any) -> str:
        """Return the response as stored, or raise AnswerInvalid naming the problem."""
        raise NotImplementedError

    def simulate(self, ctx: Context, rng: np.random.Generator) -> Any:
        """Return a response a participant could give (for simulations and load tests)."""
        raise NotImplementedError

    def export_fields(self, ctx: Context, stored: str | None) -> dict[str, str]:
        """Return the kind's extra export columns for one answer (empty for most kinds)."""
        return _checked(ctx.trial, stored)


def _checked(trial: Trial, stored: str | None) -> dict[str, str]:
    """Return the ``catch`` and ``correct`` columns of a trial with an expected answer."""
    if trial.expected is None:
        return {}
    return {
        "catch": "true" if trial.catch else "",
        "correct": "" if stored is None else ("true" if stored == trial.expected else "false"),
    }


class ForcedChoice(Kind):
    """Choose one of the block's labels."""

    name = "forced_choice"
    block_kind = "forced_choice"

    def show(self, ctx: Context, sequence: ClipSequence) -> dict[str, Any]:
        doc = super().show(ctx, sequence)
        if ctx.trial.practice and ctx.trial.expected is not None:
            doc["expected"] = ctx.trial.expected  # practice feedback; never for test trials
        return doc

    def normalise(self, ctx: Context, response: Any) -> str:
        assert isinstance(ctx.block, ForcedChoiceBlock)
        ids = [c.id for c in ctx.block.choices]
        if response not in ids:
            raise AnswerInvalid(f"response must be one of {', '.join(ids)}, not {response!r}")
        return str(response)

    def simulate(self, ctx: Context, rng: np.random.Generator) -> Any:
        assert isinstance(ctx.block, ForcedChoiceBlock)
        return ctx.block.choices[int(rng.integers(len(ctx.block.choices)))].id


class Pairwise(Kind):
    """Say which of two stimuli is preferred: ``A`` (shown first) or ``B``."""

    name = "pairwise"
    block_kind = "pairwise"

    def show(self, ctx: Context, sequence: ClipSequence) -> dict[str, Any]:
        sides = ab_sides(ctx.trial, ctx.first)
        return {
            "sides": [
                {"side": side, "clips": sequence([*s.context, s.target])}
                for side, s in zip("AB", sides, strict=True)
            ]
        }

    def normalise(self, ctx: Context, response: Any) -> str:
        if response not in ("A", "B"):
            raise AnswerInvalid(f"response must be 'A' or 'B', not {response!r}")
        a, b = ab_sides(ctx.trial, ctx.first)
        return a.id if response == "A" else b.id

    def simulate(self, ctx: Context, rng: np.random.Generator) -> Any:
        return "A" if rng.random() < 0.5 else "B"

    def export_fields(self, ctx: Context, stored: str | None) -> dict[str, str]:
        first, _ = ab_sides(ctx.trial, ctx.first)
        condition = {s.id: s.condition for s in ctx.trial.stimuli}
        return {
            "pair": ctx.trial.id,
            "first": first.id,
            "chosen": stored or "",
            "chosen_condition": condition.get(stored or "", ""),
        }


class QuestionKind(Kind):
    """One item of a questionnaire block."""

    name = "question"
    block_kind = "questionnaire"
    plays_media = False
    records = COMMON_RECORDS

    def show(self, ctx: Context, sequence: ClipSequence) -> dict[str, Any]:
        assert ctx.trial.question is not None
        return {"question": question_doc(ctx.trial.question)}

    def normalise(self, ctx: Context, response: Any) -> str:
        question = ctx.trial.question
        assert question is not None
        return normalise_question_answer(question, response)

    def simulate(self, ctx: Context, rng: np.random.Generator) -> Any:
        question = ctx.trial.question
        assert question is not None
        return simulate_question_answer(question, rng)


CALIBRATED = "confirmed"


class HeadphoneCheck(Kind):
    """A hearing-check trial: the calibration (confirm the volume) or a three-interval choice."""

    name = "headphone_check"
    block_kind = "headphone_check"

    def show(self, ctx: Context, sequence: ClipSequence) -> dict[str, Any]:
        trial = ctx.trial
        doc: dict[str, Any] = {"clips": sequence([trial.target or ""]), "step": "calibration"}
        if trial.attempt is not None:
            assert isinstance(ctx.block, HeadphoneCheckBlock)
            # Where the three intervals are in the sound (seconds), to light up the one playing.
            spans = [
                (i * (hearing.INTERVAL_S + hearing.GAP_S), hearing.INTERVAL_S)
                for i in range(hearing.INTERVALS)
            ]
            doc.update(
                step=trial.levels["test"],
                attempt=trial.attempt,
                intervals=[[start, start + length] for start, length in spans],
            )
        return doc

    def normalise(self, ctx: Context, response: Any) -> str:
        if ctx.trial.attempt is None:
            if response != CALIBRATED:
                raise AnswerInvalid(f"the calibration is answered {CALIBRATED!r}, not {response!r}")
            return CALIBRATED
        if response not in ("1", "2", "3"):
            raise AnswerInvalid(f"response must be the interval '1', '2' or '3', not {response!r}")
        return str(response)

    def simulate(self, ctx: Context, rng: np.random.Generator) -> Any:
        if ctx.trial.attempt is None:
            return CALIBRATED
        # A listener on headphones: right 9 times in 10.
        if ctx.trial.expected is not None and rng.random() < 0.9:
            return ctx.trial.expected
        return str(int(rng.integers(1, 4)))


def question_doc(q: Question) -> dict[str, Any]:
    """Return what the browser needs to ask a question (also the demographics page's)."""
    return {
        "id": q.id,
        "type": q.type,
        "text": q.text,
        "required": q.required,
        "options": [{"id": o.id, "label": o.label} for o in q.options],
        "min": q.min,
        "max": q.max,
        "min_label": q.min_label,
        "max_label": q.max_label,
    }


def normalise_question_answer(question: Question, response: Any) -> str:
    """Check an answer to a question (demographic or questionnaire) and return it as text."""
    if response is None or (isinstance(response, str) and not response.strip()):
        if question.required:
            raise AnswerInvalid(f"{question.id}: an answer is required", "problem.required")
        return ""
    if question.type == "yes_no":
        if response not in ("yes", "no"):
            raise AnswerInvalid(
                f"{question.id}: answer 'yes' or 'no', not {response!r}", "problem.not_an_option"
            )
        return str(response)
    if question.type == "choice":
        ids = [o.id for o in question.options]
        if response not in ids:
            raise AnswerInvalid(
                f"{question.id}: must be one of {', '.join(ids)}", "problem.not_an_option"
            )
        return str(response)
    if question.type in ("number", "scale"):
        # JSON true/false would pass float() as 1/0; they are not numbers a participant typed.
        not_a_number = AnswerInvalid(
            f"{question.id}: {response!r} is not a number", "problem.not_a_number"
        )
        if isinstance(response, bool):
            raise not_a_number
        try:
            value = float(response)
        except (TypeError, ValueError):
            raise not_a_number from None
        if not math.isfinite(value):
            raise not_a_number
        if question.type == "scale" and value != int(value):
            raise AnswerInvalid(
                f"{question.id}: a scale answer is a whole number", "problem.whole_number"
            )
        if (question.min is not None and value < question.min) or (
            question.max is not None and value > question.max
        ):
            low = "" if question.min is None else f"{question.min:g}"
            high = "" if question.max is None else f"{question.max:g}"
            raise AnswerInvalid(
                f"{question.id}: {value:g} is outside {low}..{high}",
                "problem.outside",
                low=low,
                high=high,
            )
        # Whole numbers without ".0"; others in the shortest form that reads back exactly
        # (``:g`` would keep only 6 significant digits).
        return str(int(value)) if value.is_integer() else repr(value)
    if not isinstance(response, str):
        raise AnswerInvalid(
            f"{question.id}: the answer must be text, not {response!r}", "problem.not_an_option"
        )
    text = response
    if len(text) > MAX_TEXT_ANSWER:
        raise AnswerInvalid(
            f"{question.id}: at most {MAX_TEXT_ANSWER} characters",
            "problem.too_long",
            n=MAX_TEXT_ANSWER,
        )
    return text


def simulate_question_answer(question: Question, rng: np.random.Generator) -> Any:
    """Return a plausible answer to a question."""
    if question.type == "yes_no":
        return "yes" if rng.random() < 0.5 else "no"
    if question.type == "choice":
        return question.options[int(rng.integers(len(question.options)))].id
    if question.type in ("number", "scale"):
        # An age-like 18..60 where the question leaves a bound open, kept inside the bounds set.
        low, high = question.min, question.max
        if low is None:
            low = 18.0 if high is None else min(18.0, high)
        if high is None:
            high = max(60.0, low)
        if math.ceil(low) <= math.floor(high):
            return int(rng.integers(math.ceil(low), math.floor(high) + 1))
        return float(rng.uniform(low, high))  # no whole number in the range
    return "simulated answer"


KINDS: Mapping[str, Kind] = {
    k.name: k for k in (ForcedChoice(), Pairwise(), QuestionKind(), HeadphoneCheck())
}


def kind_of(name: str) -> Kind:
    """Return the registered kind (KeyError for an unknown name)."""
    return KINDS[name]


def kind_of_block(block_kind: str) -> Kind:
    """Return the kind of the items of a block of this YAML kind (KeyError if none)."""
    for kind in KINDS.values():
        if kind.block_kind == block_kind:
            return kind
    raise KeyError(block_kind)
