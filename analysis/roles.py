"""Decide which factor is the audio channel, the visual channel and the context."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from analysis.errors import AnalysisInputError

ROLE_FLAGS = {"audio": "--audio-factor", "visual": "--visual-factor", "context": "--context-factor"}


@dataclass(frozen=True)
class Roles:
    """Factor (column) names playing the audio, visual and context roles.

    ``context`` is None for a study without a context factor.
    """

    audio: str
    visual: str
    context: str | None = None


def resolve_roles(
    definition: dict[str, Any] | None,
    *,
    audio: str | None = None,
    visual: str | None = None,
    context: str | None = None,
) -> Roles:
    """Resolve factor roles from the definition's ``factors[*].role``, flags taking precedence.

    Parameters
    ----------
    definition : dict or None
        The experiment definition, or None when the export has none.
    audio, visual, context : str, optional
        Factor names given on the command line (``--audio-factor`` ...).

    Returns
    -------
    Roles

    Raises
    ------
    AnalysisInputError
        When the audio or visual factor cannot be told, naming the flags to give; when a
        role is declared by two factors; when a flag names a factor the definition lacks.

    Examples
    --------
    >>> resolve_roles(None, audio="voice", visual="face", context="scene")
    Roles(audio='voice', visual='face', context='scene')
    """
    given = {"audio": audio, "visual": visual, "context": context}
    factors = (definition or {}).get("factors") or {}
    declared: dict[str, str] = {}
    for name, spec in factors.items():
        role = (spec or {}).get("role") if isinstance(spec, dict) else None
        if role in ROLE_FLAGS:
            if role in declared:
                raise AnalysisInputError(
                    f"the definition gives role {role!r} to two factors ({declared[role]!r} and "
                    f"{name!r}); choose one with {ROLE_FLAGS[role]}"
                )
            declared[role] = str(name)
    for role, name in given.items():
        if name is not None and factors and name not in factors:
            raise AnalysisInputError(
                f"{ROLE_FLAGS[role]} {name!r}: the definition declares no such factor "
                f"(factors: {', '.join(map(str, factors))})"
            )
    chosen = {role: given[role] or declared.get(role) for role in ROLE_FLAGS}
    missing = [role for role in ("audio", "visual") if not chosen[role]]
    if missing:
        where = (
            "there is no experiment definition"
            if definition is None
            else ("the definition declares no factor with role " + " or ".join(map(repr, missing)))
        )
        raise AnalysisInputError(
            f"cannot tell which factors are the audio, visual and context channels: {where}; "
            "give --audio-factor NAME --visual-factor NAME and (if the study has one) "
            "--context-factor NAME"
        )
    if len({chosen["audio"], chosen["visual"], chosen["context"]} - {None}) < len(
        [v for v in chosen.values() if v]
    ):
        raise AnalysisInputError(
            f"one factor cannot play two roles: audio={chosen['audio']!r}, "
            f"visual={chosen['visual']!r}, context={chosen['context']!r}"
        )
    return Roles(
        audio=str(chosen["audio"]), visual=str(chosen["visual"]), context=chosen["context"]
    )
