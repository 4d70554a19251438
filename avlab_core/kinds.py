"""Trial kinds: what each records and how an answer to it is checked.

One entry per kind, with the same name in the YAML (block kind), here, in
``static/js/kinds/<kind>.js``, in the database (``presentation.kind``) and in the export's
``kind`` column. A new kind is one class here, one JS module and one registry entry.
Pure: no Flask, no database.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from avlab_core.definition import (
    ForcedChoiceBlock,
    PairwiseBlock,
    Question,
    QuestionnaireBlock,
    Trial,
)

MAX_TEXT_ANSWER = 5000


class AnswerInvalid(ValueError):
    """An answer that does not fit its trial; the message says why."""


@dataclass(frozen=True)
class Context:
    """What a kind needs to judge an answer: the trial, its block and the stored plan item."""

    trial: Trial
    block: ForcedChoiceBlock | PairwiseBlock | QuestionnaireBlock
    first: str | None = None  # pairwise: the stimulus shown first


class Kind:
    """Base of the kinds; subclasses set ``name`` and implement the two methods."""

    name: ClassVar[str]
    plays_media: ClassVar[bool] = True  # False: no playback log is kept for its answers

    def normalise(self, ctx: Context, response: Any) -> str:
        """Return the response as stored, or raise AnswerInvalid naming the problem."""
        raise NotImplementedError

    def simulate(self, ctx: Context, rng: np.random.Generator) -> Any:
        """Return a response a participant could give (for simulations and load tests)."""
        raise NotImplementedError

    def export_fields(self, ctx: Context, stored: str | None) -> dict[str, str]:
        """Return the kind's extra export columns for one answer (empty for most kinds)."""
        return {}


class ForcedChoice(Kind):
    """Choose one of the block's labels."""

    name = "forced_choice"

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

    def _sides(self, ctx: Context) -> tuple[str, str]:
        ids = [s.id for s in ctx.trial.stimuli]
        first = ctx.first if ctx.first in ids else ids[0]
        second = ids[1] if first == ids[0] else ids[0]
        return first, second

    def normalise(self, ctx: Context, response: Any) -> str:
        if response not in ("A", "B"):
            raise AnswerInvalid(f"response must be 'A' or 'B', not {response!r}")
        first, second = self._sides(ctx)
        return first if response == "A" else second

    def simulate(self, ctx: Context, rng: np.random.Generator) -> Any:
        return "A" if rng.random() < 0.5 else "B"

    def export_fields(self, ctx: Context, stored: str | None) -> dict[str, str]:
        first, _ = self._sides(ctx)
        condition = {s.id: s.condition for s in ctx.trial.stimuli}
        return {
            "pair": ctx.trial.id,
            "first": first,
            "chosen": stored or "",
            "chosen_condition": condition.get(stored or "", ""),
        }


class QuestionKind(Kind):
    """One item of a questionnaire block."""

    name = "question"
    plays_media = False

    def normalise(self, ctx: Context, response: Any) -> str:
        question = ctx.trial.question
        assert question is not None
        return normalise_question_answer(question, response)

    def simulate(self, ctx: Context, rng: np.random.Generator) -> Any:
        question = ctx.trial.question
        assert question is not None
        return simulate_question_answer(question, rng)


def normalise_question_answer(question: Question, response: Any) -> str:
    """Check an answer to a question (demographic or questionnaire) and return it as text."""
    if response is None or (isinstance(response, str) and not response.strip()):
        if question.required:
            raise AnswerInvalid(f"{question.id}: an answer is required")
        return ""
    if question.type == "yes_no":
        if response not in ("yes", "no"):
            raise AnswerInvalid(f"{question.id}: answer 'yes' or 'no', not {response!r}")
        return str(response)
    if question.type == "choice":
        ids = [o.id for o in question.options]
        if response not in ids:
            raise AnswerInvalid(f"{question.id}: must be one of {', '.join(ids)}")
        return str(response)
    if question.type in ("number", "scale"):
        # JSON true/false would pass float() as 1/0; they are not numbers a participant typed.
        if isinstance(response, bool):
            raise AnswerInvalid(f"{question.id}: {response!r} is not a number")
        try:
            value = float(response)
        except (TypeError, ValueError):
            raise AnswerInvalid(f"{question.id}: {response!r} is not a number") from None
        if not math.isfinite(value):
            raise AnswerInvalid(f"{question.id}: {response!r} is not a number")
        if question.type == "scale" and value != int(value):
            raise AnswerInvalid(f"{question.id}: a scale answer is a whole number")
        if (question.min is not None and value < question.min) or (
            question.max is not None and value > question.max
        ):
            low = "" if question.min is None else f"{question.min:g}"
            high = "" if question.max is None else f"{question.max:g}"
            raise AnswerInvalid(f"{question.id}: {value:g} is outside {low}..{high}")
        # Whole numbers without ".0"; others in the shortest form that reads back exactly
        # (``:g`` would keep only 6 significant digits).
        return str(int(value)) if value.is_integer() else repr(value)
    if not isinstance(response, str):
        raise AnswerInvalid(f"{question.id}: the answer must be text, not {response!r}")
    text = response
    if len(text) > MAX_TEXT_ANSWER:
        raise AnswerInvalid(f"{question.id}: at most {MAX_TEXT_ANSWER} characters")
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


KINDS: Mapping[str, Kind] = {k.name: k for k in (ForcedChoice(), Pairwise(), QuestionKind())}


def kind_of(name: str) -> Kind:
    """Return the registered kind (KeyError for an unknown name)."""
    return KINDS[name]
