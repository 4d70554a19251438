"""Read what the analysis needs from an experiment definition (a plain dict from YAML)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from analysis.errors import AnalysisInputError


def load_definition(path: Path) -> dict[str, Any]:
    """Load an experiment definition YAML file into a plain dict.

    Parameters
    ----------
    path : Path
        The ``experiment.yaml`` file.

    Returns
    -------
    dict
        The definition; unknown keys are kept as they are.

    Examples
    --------
    >>> load_definition(Path("examples/tutor/experiment.yaml"))["slug"]  # doctest: +SKIP
    'tutor'
    """
    from ruamel.yaml import YAML, YAMLError

    try:
        data = YAML(typ="safe", pure=True).load(path.read_text(encoding="utf-8"))
    except YAMLError as exc:
        raise AnalysisInputError(f"{path.name}: not valid YAML ({exc})") from exc
    if not isinstance(data, dict):
        raise AnalysisInputError(f"{path.name}: expected a mapping at the top level")
    return data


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


def blocks_of_kind(definition: dict[str, Any] | None, kind: str) -> list[dict[str, Any]]:
    """Return the blocks of the definition whose ``kind`` is ``kind``, in order.

    Parameters
    ----------
    definition : dict or None
        The experiment definition.
    kind : str
        ``forced_choice``, ``pairwise`` or ``questionnaire``.

    Returns
    -------
    list of dict
    """
    if not definition:
        return []
    blocks = definition.get("blocks") or []
    return [b for b in blocks if isinstance(b, dict) and b.get("kind") == kind]


def factor_levels(definition: dict[str, Any] | None) -> dict[str, list[str]]:
    """Return the declared levels of every factor, in declared order.

    Parameters
    ----------
    definition : dict or None

    Returns
    -------
    dict of str to list of str
    """
    factors = (definition or {}).get("factors") or {}
    return {
        str(name): [str(v) for v in (spec or {}).get("levels") or []]
        for name, spec in factors.items()
    }


def choice_labels(definition: dict[str, Any] | None) -> list[str]:
    """Return the choice ids of the first forced-choice block, in their declared order.

    Parameters
    ----------
    definition : dict or None

    Returns
    -------
    list of str
        Empty when the definition has no forced-choice block.
    """
    for block in blocks_of_kind(definition, "forced_choice"):
        return [str(c["id"]) for c in block.get("choices") or [] if isinstance(c, dict)]
    return []


def pairwise_spec(definition: dict[str, Any] | None) -> PairwiseSpec | None:
    """Return the conditions and pairs of the first pairwise block, or None.

    Parameters
    ----------
    definition : dict or None

    Returns
    -------
    PairwiseSpec or None
    """
    for block in blocks_of_kind(definition, "pairwise"):
        pairs = {
            str(pair["id"]): {str(s["id"]): str(s.get("condition", "")) for s in pair["stimuli"]}
            for pair in block.get("pairs") or []
        }
        conditions = [str(c) for c in block.get("conditions") or []]
        if not conditions:
            conditions = sorted({c for stimuli in pairs.values() for c in stimuli.values()})
        return PairwiseSpec(
            block=str(block.get("id", "")), conditions=tuple(conditions), pairs=pairs
        )
    return None


def questions(definition: dict[str, Any] | None) -> list[QuestionSpec]:
    """Return the questions of every questionnaire block, in order.

    Parameters
    ----------
    definition : dict or None

    Returns
    -------
    list of QuestionSpec
    """
    return [
        QuestionSpec(id=str(q["id"]), type=str(q.get("type", "text")), text=str(q.get("text", "")))
        for block in blocks_of_kind(definition, "questionnaire")
        for q in block.get("questions") or []
    ]


def exclusion_rules(definition: dict[str, Any] | None) -> list[str]:
    """Return the ``rule`` names of the definition's exclusions, in order.

    Parameters
    ----------
    definition : dict or None

    Returns
    -------
    list of str
    """
    return [
        str(e["rule"])
        for e in (definition or {}).get("exclusions") or []
        if isinstance(e, dict) and "rule" in e
    ]
