"""How a definition's problems are described: where (path and line) and what."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Issue:
    """One problem in a definition: where it is and what is wrong."""

    path: str
    line: int | None
    message: str

    def __str__(self) -> str:
        where = f"line {self.line}: " if self.line else ""
        return f"{where}{self.path or '(top level)'}: {self.message}"


class DefinitionError(ValueError):
    """A definition that cannot be imported; ``issues`` lists every problem found."""

    def __init__(self, issues: Sequence[Issue], filename: str = "experiment.yaml") -> None:
        self.issues = tuple(issues)
        self.filename = filename
        lines = "\n".join(f"  {filename} {issue}" for issue in self.issues)
        super().__init__(f"{len(self.issues)} problem(s) in the definition:\n{lines}")


# Called with (path of the field, message) for each problem found after parsing.
Report = Callable[[tuple[Any, ...], str], None]


def duplicates(
    values: Sequence[str | None], path: tuple[Any, ...], what: str, field: str = "id"
) -> Iterator[tuple[tuple[Any, ...], str]]:
    """Yield (path of the repeated field, message) for each value seen before; skip None."""
    seen: set[str] = set()
    for i, value in enumerate(values):
        if value is None:
            continue
        if value in seen:
            yield path + (i, field), f"duplicate {what} {value!r}"
        seen.add(value)
