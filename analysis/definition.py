"""What the analysis reads from an experiment definition: the validated core ``Definition``.

The analysis does not parse YAML itself: it loads ``experiment.yaml`` with
:func:`avlab_core.definition.load_definition` (the same validation, expansion and line-numbered
errors as the app's import) and reads the expanded model. Every function here takes the
``Definition`` or None (an export without a definition), so callers need not check.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from analysis.errors import AnalysisInputError
from avlab_core.definition import (
    Definition,
    DefinitionError,
    ForcedChoiceBlock,
    PairwiseBlock,
    QuestionnaireBlock,
)
from avlab_core.definition import load_definition as load_core_definition


def read_definition(path: Path) -> Definition:
    """Load and validate an experiment definition file with the core loader.

    Parameters
    ----------
    path : Path
        The ``experiment.yaml`` file (of an export folder, usually).

    Returns
    -------
    Definition
        The validated, expanded definition.

    Raises
    ------
    AnalysisInputError
        When the file is not a valid definition; the message lists every problem by field
        and line, as the import does.

    Examples
    --------
    >>> read_definition(Path("examples/tutor/experiment.yaml")).slug  # doctest: +SKIP
    'tutor'
    """
    path = Path(path)
    try:
        return load_core_definition(path.read_text(encoding="utf-8"), filename=path.name)
    except DefinitionError as exc:
        raise AnalysisInputError(f"{path}: not a valid experiment definition: {exc}") from exc


# The old name, kept importable for callers of the analysis written before the core existed.
load_definition = read_definition


@dataclass(frozen=True)
class PairwiseSpec:
    """The pairs of a pairwise block: conditions in order, stimulus id -> condition per pair."""

    block: str
    conditions: tuple[str, ...]
    pairs: dict[str, dict[str, str]] = field(default_factory=dict)


@dataclass(frozen=True)
class QuestionSpec:
    """One exit question: its id and type (``yes_no``, ``text``, ``scale``...)."""

    id: str
    type: str
    text: str = ""


def forced_choice_blocks(definition: Definition | None) -> list[ForcedChoiceBlock]:
    """Return the forced-choice blocks of the definition, in order.

    Parameters
    ----------
    definition : Definition or None

    Returns
    -------
    list of ForcedChoiceBlock
    """
    if definition is None:
        return []
    return [b for b in definition.spec.blocks if isinstance(b, ForcedChoiceBlock)]


def blocks_of_kind(definition: Definition | None, kind: str) -> list[Any]:
    """Return the blocks of the definition whose ``kind`` is ``kind``, in order.

    Parameters
    ----------
    definition : Definition or None
    kind : str
        ``forced_choice``, ``pairwise``, ``questionnaire`` (or a kind added later).

    Returns
    -------
    list of block models (``avlab_core.definition.schema``)
    """
    if definition is None:
        return []
    return [b for b in definition.spec.blocks if getattr(b, "kind", None) == kind]


def pairwise_blocks(definition: Definition | None) -> list[PairwiseBlock]:
    """Return the pairwise blocks of the definition, in order.

    Parameters
    ----------
    definition : Definition or None

    Returns
    -------
    list of PairwiseBlock
    """
    if definition is None:
        return []
    return [b for b in definition.spec.blocks if isinstance(b, PairwiseBlock)]


def factor_levels(definition: Definition | None) -> dict[str, list[str]]:
    """Return the declared levels of every factor, in declared order.

    Parameters
    ----------
    definition : Definition or None

    Returns
    -------
    dict of str to list of str
    """
    if definition is None:
        return {}
    return {name: list(f.levels) for name, f in definition.spec.factors.items()}


def factor_roles(definition: Definition | None) -> dict[str, str | None]:
    """Return each declared factor's ``role`` (None where the definition gives none).

    Parameters
    ----------
    definition : Definition or None

    Returns
    -------
    dict of str to str or None
    """
    if definition is None:
        return {}
    return {name: f.role for name, f in definition.spec.factors.items()}


def forced_choice_trial_ids(definition: Definition | None) -> list[str]:
    """Return the trial ids of every forced-choice block (practice too), in definition order.

    Parameters
    ----------
    definition : Definition or None

    Returns
    -------
    list of str
        Empty without a definition.
    """
    if definition is None:
        return []
    ids = (t.id for b in forced_choice_blocks(definition) for t in definition.trials[b.id])
    return list(dict.fromkeys(ids))


def context_emotions(
    definition: Definition | None, *, context: str, channels: list[str], labels: list[str]
) -> dict[str, str]:
    """Return the emotion each context level calls for, where the design says so.

    The tutor design says it through its pairwise block: each pair fixes a situation and
    the emotion of the voice (``{situation: correct, audio: happy}``). A level is tied to an
    emotion when every pair naming it gives the same choice label in a channel factor.

    Parameters
    ----------
    definition : Definition or None
    context : str
        The context factor.
    channels : list of str
        The channel factors (audio, visual) whose levels may name a choice.
    labels : list of str
        The forced-choice labels.

    Returns
    -------
    dict of str to str
        Context level -> label; empty unless every level of the context is tied to exactly
        one label and no two levels to the same one.
    """
    levels = factor_levels(definition).get(context, [])
    found: dict[str, set[str]] = {}
    for block in pairwise_blocks(definition):
        for pair in block.pairs:
            level = pair.levels.get(context)
            named = {pair.levels[c] for c in channels if pair.levels.get(c) in labels}
            if level is not None and named:
                found.setdefault(level, set()).update(named)
    ties = {level: next(iter(e)) for level, e in found.items() if len(e) == 1}
    if not levels or set(ties) != set(levels) or len(set(ties.values())) < len(ties):
        return {}
    return {level: ties[level] for level in levels}


def choice_labels(definition: Definition | None) -> list[str]:
    """Return the choice ids of the first forced-choice block, in their declared order.

    Parameters
    ----------
    definition : Definition or None

    Returns
    -------
    list of str
        Empty when the definition has no forced-choice block.
    """
    blocks = forced_choice_blocks(definition)
    return [c.id for c in blocks[0].choices] if blocks else []


def pairwise_spec(definition: Definition | None) -> PairwiseSpec | None:
    """Return the conditions and pairs of the first pairwise block, or None.

    Parameters
    ----------
    definition : Definition or None

    Returns
    -------
    PairwiseSpec or None
    """
    blocks = pairwise_blocks(definition)
    if not blocks:
        return None
    block = blocks[0]
    pairs = {pair.id: {s.id: s.condition for s in pair.stimuli} for pair in block.pairs}
    return PairwiseSpec(block=block.id, conditions=tuple(block.conditions), pairs=pairs)


def questions(definition: Definition | None) -> list[QuestionSpec]:
    """Return the questions of every questionnaire block, in order.

    Parameters
    ----------
    definition : Definition or None

    Returns
    -------
    list of QuestionSpec
    """
    if definition is None:
        return []
    return [
        QuestionSpec(id=q.id, type=q.type, text=q.text)
        for block in definition.spec.blocks
        if isinstance(block, QuestionnaireBlock)
        for q in block.questions
    ]


def exclusion_rules(definition: Definition | None) -> list[str]:
    """Return the ``rule`` names of the definition's exclusions, in order.

    Parameters
    ----------
    definition : Definition or None

    Returns
    -------
    list of str
    """
    if definition is None:
        return []
    return [e.rule for e in definition.spec.exclusions]


def spelling_key(identifier: str) -> str:
    """Return an id with ``-`` and ``_`` made the same, for matching ids spelt either way.

    Ids may use both characters; an export converted from another tool (or written by hand)
    often swaps one for the other, and that alone must not make it unreadable.

    Parameters
    ----------
    identifier : str

    Returns
    -------
    str

    Examples
    --------
    >>> spelling_key("happy-bimodal") == spelling_key("happy_bimodal")
    True
    """
    return identifier.replace("-", "_")


def canonical_ids(known: list[str]) -> dict[str, str]:
    """Map the spelling key of each known id to the id, leaving out keys two ids share.

    Parameters
    ----------
    known : list of str
        The definition's ids (e.g. the stimuli of a pair).

    Returns
    -------
    dict of str to str
        ``spelling_key(id) -> id`` for each id whose key is unique among ``known``.

    Examples
    --------
    >>> canonical_ids(["a-b", "c_d", "c-d"])
    {'a_b': 'a-b'}
    """
    keys: dict[str, list[str]] = {}
    for identifier in known:
        keys.setdefault(spelling_key(identifier), []).append(identifier)
    return {key: ids[0] for key, ids in keys.items() if len(ids) == 1}
