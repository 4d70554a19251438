"""Cross-field checks of a parsed definition: ids unique, clips and factors referenced exist."""

from __future__ import annotations

from collections.abc import Container, Mapping, Sequence
from typing import Any

from avlab_core.definition.errors import Report, duplicates
from avlab_core.definition.model import Trial
from avlab_core.definition.schema import (
    DefinitionSpec,
    FactorialSpec,
    ForcedChoiceBlock,
    HeadphoneCheckBlock,
    PairwiseBlock,
    QuestionnaireBlock,
    Stimulus,
    TrialSpec,
)

RULES_WITH_MAX = ("stalls_over", "onset_lag_over", "exposures_over", "catch_failed_over")


def check_definition(
    spec: DefinitionSpec,
    clips: Container[str],
    expanded: Sequence[tuple[Trial, ...]],
    report: Report,
) -> None:
    """Report every cross-field problem: repeated ids, unknown clips, factors and levels."""
    for path, message in duplicates([b.id for b in spec.blocks], ("blocks",), "block id"):
        report(path, message)
    for i, q in enumerate(spec.demographics):
        for rel, message in q.problems():
            report(("demographics", i) + rel, message)
    for path, message in duplicates(
        [q.id for q in spec.demographics], ("demographics",), "question id"
    ):
        report(path, message)
    block_ids = {b.id for b in spec.blocks}
    for i, lst in enumerate(spec.lists):
        for j, block_id in enumerate(lst.blocks):
            if block_id not in block_ids:
                report(("lists", i, "blocks", j), f"unknown block {block_id!r}")
    for path, message in duplicates([lst.id for lst in spec.lists], ("lists",), "list id"):
        report(path, message)
    for i, rule in enumerate(spec.exclusions):
        needs_max = rule.rule in RULES_WITH_MAX
        if needs_max and rule.max is None:
            report(("exclusions", i), f"rule {rule.rule} needs `max`")
        if not needs_max and rule.max is not None:
            report(("exclusions", i, "max"), f"rule {rule.rule} takes no `max`")
    for b, block in enumerate(spec.blocks):
        path = ("blocks", b)
        if isinstance(block, ForcedChoiceBlock):
            _check_forced_choice(spec, block, expanded[b], clips, path, report)
        if isinstance(block, ForcedChoiceBlock | PairwiseBlock):
            for factor in block.order.max_run:
                if factor not in spec.factors:
                    report(path + ("order", "max_run", factor), f"unknown factor {factor!r}")
        if isinstance(block, PairwiseBlock):
            _check_pairwise(spec, block, clips, path, report)
        if isinstance(block, HeadphoneCheckBlock) and block.pass_score > block.trials:
            report(
                path + ("pass_score",),
                f"pass_score ({block.pass_score}) is more than the {block.trials} trials",
            )
        if isinstance(block, QuestionnaireBlock):
            for q, question in enumerate(block.questions):
                for rel, message in question.problems():
                    report(path + ("questions", q) + rel, message)
            for p, message in duplicates(
                [q.id for q in block.questions], path + ("questions",), "question id"
            ):
                report(p, message)


def _check_forced_choice(
    spec: DefinitionSpec,
    block: ForcedChoiceBlock,
    trials: Sequence[Trial],
    clips: Container[str],
    path: tuple[Any, ...],
    report: Report,
) -> None:
    """Check choices, and each trial's id, levels and clips where the author wrote them."""
    for p, message in duplicates([c.id for c in block.choices], path + ("choices",), "choice id"):
        report(p, message)
    for p, message in duplicates(
        [c.key for c in block.choices], path + ("choices",), "key", field="key"
    ):
        report(p, message)
    choice_ids = [c.id for c in block.choices]
    if block.feedback is not None and block.feedback not in spec.factors:
        report(path + ("feedback",), f"feedback names unknown factor {block.feedback!r}")
    seen: set[str] = set()
    listed = () if isinstance(block.trials, FactorialSpec) else block.trials
    for section, specs in (("practice", block.practice), ("trials", listed)):
        for i, t in enumerate(specs):
            at = path + (section, i)
            if t.id in seen:
                report(at + ("id",), f"trial id {t.id!r} appears twice in block {block.id}")
            seen.add(t.id)
            _check_levels(spec, t.levels, at, f"trial {t.id}", report)
            _check_clips(t, at, f"trial {t.id}", clips, report)
            right = t.levels.get(block.feedback or "") if section == "practice" else None
            if right is not None and t.catch is None and right not in choice_ids:
                report(
                    at + ("levels", block.feedback),
                    f"feedback takes the right answer from {block.feedback}, but {right!r} "
                    f"is not one of the choices ({', '.join(choice_ids)})",
                )
            if t.catch is not None and t.catch not in choice_ids:
                report(
                    at + ("catch",),
                    f"catch answer {t.catch!r} is not one of the choices ({', '.join(choice_ids)})",
                )
    if isinstance(block.trials, FactorialSpec):
        _check_factorial(
            block.trials,
            [t for t in trials if not t.practice],
            seen,
            clips,
            path + ("trials",),
            report,
        )


def _check_factorial(
    fs: FactorialSpec,
    trials: Sequence[Trial],
    seen: set[str],
    clips: Container[str],
    path: tuple[Any, ...],
    report: Report,
) -> None:
    """Check the trials a factorial made, once per template rather than once per trial."""
    repeated = []
    for trial in trials:
        if trial.id in seen:
            repeated.append(trial.id)
        seen.add(trial.id)
    if repeated:
        report(
            path + ("id",),
            f"the id template gives trial id(s) {_some(repeated)} twice; "
            "name every factor of the factorial in it",
        )
    plays = [(("context", j), [t.context[j] for t in trials]) for j in range(len(fs.context))]
    plays.append((("target",), [t.target or "" for t in trials]))
    for rel, clip_ids in plays:
        missing = [c for c in dict.fromkeys(clip_ids) if c not in clips]
        if missing:
            report(path + rel, f"plays clip(s) {_some(missing)}, which are not in `media`")


def _some(values: Sequence[str], shown: int = 3) -> str:
    """Return the first few values quoted, and how many more there are."""
    text = ", ".join(repr(v) for v in values[:shown])
    return text + (f" and {len(values) - shown} more" if len(values) > shown else "")


def _check_pairwise(
    spec: DefinitionSpec,
    block: PairwiseBlock,
    clips: Container[str],
    path: tuple[Any, ...],
    report: Report,
) -> None:
    """Check each pair's id, levels, stimuli and their clips."""
    for p, message in duplicates([pair.id for pair in block.pairs], path + ("pairs",), "pair id"):
        report(p, message)
    for p, pair in enumerate(block.pairs):
        at = path + ("pairs", p)
        _check_levels(spec, pair.levels, at, f"pair {pair.id}", report)
        for s, stim in enumerate(pair.stimuli):
            stim_at = at + ("stimuli", s)
            if stim.condition not in block.conditions:
                report(
                    stim_at + ("condition",),
                    f"condition {stim.condition!r} is not one of the block's "
                    f"conditions ({', '.join(block.conditions)})",
                )
            _check_levels(spec, stim.levels, stim_at, f"stimulus {stim.id}", report)
            _check_clips(stim, stim_at, f"stimulus {stim.id}", clips, report)
        if pair.stimuli[0].id == pair.stimuli[1].id:
            report(at + ("stimuli", 1, "id"), "the two stimuli need different ids")


def _check_clips(
    item: TrialSpec | Stimulus,
    path: tuple[Any, ...],
    what: str,
    clips: Container[str],
    report: Report,
) -> None:
    for j, clip_id in enumerate(item.context):
        if clip_id not in clips:
            report(path + ("context", j), f"{what} plays clip {clip_id!r}, which is not in `media`")
    if item.target not in clips:
        report(path + ("target",), f"{what} plays clip {item.target!r}, which is not in `media`")


def _check_levels(
    spec: DefinitionSpec,
    levels: Mapping[str, str],
    path: tuple[Any, ...],
    what: str,
    report: Report,
) -> None:
    for name, level in levels.items():
        at = path + ("levels", name)
        if name not in spec.factors:
            report(at, f"{what} sets unknown factor {name!r}")
        elif level not in spec.factors[name].levels:
            report(
                at,
                f"{what} sets {name}={level!r}, not a level of {name} "
                f"({', '.join(spec.factors[name].levels)})",
            )
