"""The study builder's YAML: text -> plain data (mistakes in plain words), data -> text.

Written as the shipped examples are: short lists and mappings of plain values on one line,
texts of several lines as ``|`` blocks. Pure.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from typing import Any

from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq
from ruamel.yaml.error import MarkedYAMLError, YAMLError
from ruamel.yaml.scalarstring import DoubleQuotedScalarString, LiteralScalarString

from avlab_core.definition.errors import DefinitionError, Issue
from avlab_core.definition.yaml_errors import explain


def load_data(text: str) -> dict[str, Any]:
    """Return the data of a YAML text, plain dicts and lists; DefinitionError (in plain words,
    as the editor says it) when it is not YAML or not a mapping."""
    try:
        data = YAML(typ="safe", pure=True).load(text)
    except MarkedYAMLError as exc:
        line, message = explain(exc, text)
        raise DefinitionError([Issue("", line, message)]) from None
    except YAMLError as exc:
        raise DefinitionError([Issue("", None, f"not valid YAML: {exc}")]) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise DefinitionError([Issue("", 1, "the definition must be a mapping of keys")])
    return data


_FLOW_WIDTH = 88


def _styled(value: Any, indent: int = 0) -> Any:
    """Return the value in ruamel's containers, styled as the examples are written: short
    lists and mappings of plain values on one line, texts of several lines as blocks."""
    if isinstance(value, dict):
        out = CommentedMap((_quoted(k), _styled(v, indent + 2)) for k, v in value.items())
        if value and all(_plain_scalar(v) for v in value.values()):
            if len(repr(value)) + indent < _FLOW_WIDTH - 10:
                out.fa.set_flow_style()
        return out
    if isinstance(value, list):
        seq = CommentedSeq(_styled(v, indent + 2) for v in value)
        if all(_plain_scalar(v) for v in value) and len(repr(value)) + indent < _FLOW_WIDTH - 10:
            seq.fa.set_flow_style()
        return seq
    if isinstance(value, str) and "\n" in value.rstrip("\n") and _literal_ok(value):
        return LiteralScalarString(value)
    return _quoted(value)


def _quoted(value: Any) -> Any:
    # ruamel writes a text that starts with '?' or ':' unquoted in a flow mapping ({k: ?0}),
    # which reads back as something else or not at all: such a text is written quoted.
    if isinstance(value, str) and value[:1] in ("?", ":"):
        return DoubleQuotedScalarString(value)
    return value


def _plain_scalar(value: Any) -> bool:
    return not isinstance(value, dict | list) and not (isinstance(value, str) and "\n" in value)


def _literal_ok(text: str) -> bool:
    # A literal block keeps a text exactly only when no line ends in spaces or tabs and it
    # starts with no space; other texts are written quoted.
    return (
        not text.startswith((" ", "\t"))
        and all(line == line.rstrip(" \t") for line in text.split("\n"))
        and "\t" not in text
        and "\r" not in text
        and not text.endswith("\n\n")
    )


def to_yaml(data: Mapping[str, Any]) -> str:
    """Return the YAML of a definition's data, written as the shipped examples are."""
    yaml = YAML(typ="rt", pure=True)
    yaml.width = _FLOW_WIDTH
    yaml.indent(mapping=2, sequence=4, offset=2)
    out = io.StringIO()
    yaml.dump(_styled(dict(data)), out)
    return out.getvalue()
