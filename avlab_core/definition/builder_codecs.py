"""The study builder's codecs: one value of a definition <-> the text of a form field.

A codec writes a value as the builder's form shows it (``encode``: text, a record of texts, rows
of them) and reads it back (``decode``). ``encode`` raises ``Unfit`` for a value it cannot say
exactly; ``avlab_core.definition.builder_form`` then keeps that value as written in YAML. Pure.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

Path = tuple[str | int, ...]


class Unfit(ValueError):
    """A value the form cannot hold exactly (it is kept as written in YAML instead)."""


class BadForm(ValueError):
    """A form sent to ``from_form`` that is not shaped as ``to_form`` makes them."""


_INT = re.compile(r"^-?\d+$")


@dataclass(frozen=True)
class Text:
    """A text field: ``widget`` text, long (a text area) or choice (``options``)."""

    widget: str = "text"
    options: tuple[str, ...] = ()

    def encode(self, value: Any) -> str:
        """Return the field's text for a value (Unfit if it is not text)."""
        if type(value) is not str or value == "":
            raise Unfit(value)
        return value

    def decode(self, text: str) -> Any:
        """Return the value of the field's text."""
        return text


@dataclass(frozen=True)
class Number:
    """A number field (``whole``: an integer)."""

    whole: bool = False

    @property
    def widget(self) -> str:
        """The input's type."""
        return "number"

    def encode(self, value: Any) -> str:
        """Return the number as typed (Unfit for anything else)."""
        if type(value) is int or (type(value) is float and not self.whole):
            return repr(value)
        raise Unfit(value)

    def decode(self, text: str) -> Any:
        """Return the typed number (text that is no number stays text: validation names it)."""
        text = text.strip()
        if _INT.match(text):
            return int(text)
        try:
            return text if self.whole else float(text)
        except ValueError:
            return text


@dataclass(frozen=True)
class Flag:
    """Yes or no (or not written: the default)."""

    widget: str = "flag"

    def encode(self, value: Any) -> str:
        """Return ``true`` or ``false``."""
        if type(value) is not bool:
            raise Unfit(value)
        return "true" if value else "false"

    def decode(self, text: str) -> Any:
        """Return the flag (other text stays text: validation names it)."""
        return {"true": True, "false": False}.get(text, text)


@dataclass(frozen=True)
class Items:
    """A list written as text: ``a, b, c`` (``sep`` ``, ``) or one item per line (``\\n``);
    with ``pairs``, each item is ``name=value`` (a mapping; ``whole``: integer values)."""

    sep: str = ", "
    pairs: bool = False
    whole: bool = False

    @property
    def widget(self) -> str:
        """A text area for one item per line, else a text field."""
        return "long" if self.sep == "\n" else "text"

    def _item(self, text: Any) -> str:
        if type(text) is not str or not text or text != text.strip() or "\n" in text:
            raise Unfit(text)
        if self.sep.strip() and self.sep.strip() in text:
            raise Unfit(text)
        return text

    def encode(self, value: Any) -> str:
        """Return the list (or mapping) as text."""
        if self.pairs:
            if type(value) is not dict or not value:
                raise Unfit(value)
            out = []
            for name, v in value.items():
                if self.whole and type(v) is not int:
                    raise Unfit(v)
                text = str(v) if self.whole else v
                if "=" in self._item(name) or "=" in self._item(text):
                    raise Unfit(name)
                out.append(f"{name}={text}")
            return self.sep.join(out)
        if type(value) is not list or not value:
            raise Unfit(value)
        return self.sep.join(self._item(v) for v in value)

    def decode(self, text: str) -> Any:
        """Return the list (or mapping) the text says."""
        parts = [p.strip() for p in text.split(self.sep.strip() or "\n") if p.strip()]
        if not self.pairs:
            return parts
        out: dict[str, Any] = {}
        for part in parts:
            name, _, v = part.partition("=")
            v = v.strip()
            out[name.strip()] = int(v) if self.whole and _INT.match(v) else v
        return out


@dataclass(frozen=True)
class Options(Items):
    """A choice question's options, ``id=label, ...`` (a list of ``{id, label}``)."""

    pairs: bool = True

    def encode(self, value: Any) -> str:
        """Return the options as ``id=label`` items."""
        if type(value) is not list or not all(
            type(o) is dict and list(o) == ["id", "label"] for o in value
        ):
            raise Unfit(value)
        return super().encode({o["id"]: o["label"] for o in value} if value else {})

    def decode(self, text: str) -> Any:
        """Return the list of ``{id, label}``."""
        return [{"id": k, "label": v} for k, v in super().decode(text).items()]


Scalar = Text | Number | Flag | Items


@dataclass(frozen=True)
class Sub:
    """One field of a record: where its value is in the record, its label and its codec."""

    path: Path
    label: str
    codec: Scalar

    @property
    def name(self) -> str:
        """The field's name in the form (its path, dotted)."""
        return ".".join(str(p) for p in self.path)


@dataclass(frozen=True)
class Record:
    """A mapping shown as a set of fields (``many``: a list of them, rows; ``keyed``: a
    mapping of them by name, rows whose first field is the name)."""

    subs: tuple[Sub, ...]
    many: bool = False
    keyed: str | None = None  # the label of the name field of a keyed mapping

    @property
    def widget(self) -> str:
        """rows or group."""
        return "rows" if self.many or self.keyed else "group"

    def _one(self, value: Any) -> dict[str, str]:
        if type(value) is not dict:
            raise Unfit(value)
        out = {}
        for sub in self.subs:
            found = _get(value, sub.path)
            if found is not MISSING:
                out[sub.name] = sub.codec.encode(found)
        return out

    def _back(self, texts: Any) -> dict[str, Any]:
        if not isinstance(texts, Mapping):
            raise BadForm("a record must be an object of texts")
        out: dict[str, Any] = {}
        for sub in self.subs:
            text = texts.get(sub.name, "")
            if not isinstance(text, str):
                raise BadForm(f"{sub.name} must be text")
            if text.strip() or (text and isinstance(sub.codec, Text)):
                _put(out, sub.path, sub.codec.decode(text))
        return out

    def encode(self, value: Any) -> Any:
        """Return the record's texts (a list of them for rows)."""
        if self.keyed:
            if type(value) is not dict or not value:
                raise Unfit(value)
            return [{"name": Text().encode(k), **self._one(v)} for k, v in value.items()]
        if self.many:
            if type(value) is not list or not value:
                raise Unfit(value)
            return [self._one(v) for v in value]
        return self._one(value)

    def decode(self, texts: Any) -> Any:
        """Return the value of the record's texts (MISSING when nothing is filled in)."""
        if self.keyed or self.many:
            if not isinstance(texts, list):
                raise BadForm("rows must be a list")
            rows = [r for r in texts if isinstance(r, Mapping) and any(_text_values(r))]
            if self.keyed:
                value = {str(r.get("name", "")).strip(): self._back(r) for r in rows}
            else:
                value = [self._back(r) for r in rows]
            return value or MISSING
        return self._back(texts) or MISSING


def _text_values(row: Mapping[str, Any]) -> list[str]:
    return [v for v in row.values() if isinstance(v, str) and v.strip()]


@dataclass(frozen=True)
class Trials:
    """A block's ``trials``: a factorial (a record) or listed trials (rows)."""

    factorial: Record
    listed: Record
    widget: str = "trials"

    def encode(self, value: Any) -> dict[str, Any]:
        """Return ``{mode, factorial}`` or ``{mode, rows}``."""
        if type(value) is dict:
            return {"mode": "factorial", "factorial": self.factorial.encode(value), "rows": []}
        return {"mode": "listed", "factorial": {}, "rows": self.listed.encode(value)}

    def decode(self, texts: Any) -> Any:
        """Return the factorial mapping or the list of trials."""
        if not isinstance(texts, Mapping):
            raise BadForm("trials must be an object")
        if texts.get("mode") == "listed":
            return self.listed.decode(texts.get("rows", []))
        return self.factorial.decode(texts.get("factorial", {}))


Codec = Scalar | Record | Trials

# A value not written (a record field left blank, a key the data lacks).
MISSING: Any = object()


def _get(value: Any, path: Path) -> Any:
    for part in path:
        if isinstance(part, int):
            if type(value) is not list or part >= len(value):
                return MISSING
        elif type(value) is not dict or part not in value:
            return MISSING
        value = value[part]
    return value


def _put(target: dict[str, Any], path: Path, value: Any) -> None:
    node: Any = target
    for part, following in zip(path, path[1:], strict=False):
        empty: Any = [] if isinstance(following, int) else {}
        if isinstance(part, int):
            while len(node) <= part:
                node.append({})
            node = node[part]
        else:
            node = node.setdefault(part, empty)
    last = path[-1]
    if isinstance(last, int):
        while len(node) <= last:
            node.append({})
        node[last] = value
    else:
        node[last] = value


def same(a: Any, b: Any) -> bool:
    """Return whether two values are equal and of the same types all the way down
    (``1``, ``1.0`` and ``True`` are three different values in a definition)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return bool(a == b)
