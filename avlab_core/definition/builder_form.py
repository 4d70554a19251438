"""The study builder's form <-> a definition as data, both ways, and the YAML it writes.

The console's builder (``static/js/console/builder.js``) shows a definition as form fields
beside its YAML. This module is the one place that knows how: ``to_form(data)`` turns the data
of a definition (what YAML gives) into the form's values, ``from_form(form)`` turns them back,
and ``layout()`` describes the fields, so that the script renders whatever it is given and
knows no definition key itself.

A form value is text (a field), a record of texts (``answer``: allowed, replays...), a list of
records (``choices``, ``factors``...) or, for ``trials``, a factorial record or listed rows.
Lists are written as the author would type them: levels as ``a, b, c``, factor levels of a
trial as ``audio=happy, visual=sad``, scale labels one per line.

Nothing is lost: a key whose value the form cannot say exactly (a key it does not know, a
value of another type, text a separator would split) is *kept*: the form shows it as YAML
("kept as written in YAML") and ``from_form`` writes it back unchanged. Whether a value fits
is decided by writing it into the form and reading it back: only a value that comes back
identical (type included) is shown as fields, so ``from_form(to_form(d)) == d`` holds for any
``d`` (tests/unit/test_builder_form.py checks it with hypothesis).

The values are written and read by the codecs of ``builder_codecs``; the YAML by
``builder_yaml``. Pure: no Flask, no database.
"""

from __future__ import annotations

import itertools
import typing
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from avlab_core.definition.builder_codecs import (
    MISSING,
    BadForm,
    Codec,
    Flag,
    Items,
    Number,
    Options,
    Path,
    Record,
    Scalar,
    Sub,
    Text,
    Trials,
    Unfit,
    same,
)
from avlab_core.definition.builder_yaml import load_data, to_yaml
from avlab_core.definition.errors import DefinitionError, Issue
from avlab_core.definition.schema import (
    AnswerRules,
    BlockBase,
    Factor,
    Question,
    Requirements,
    ViewingDistance,
)
from avlab_core.definition.spec import DefinitionSpec
from avlab_core.definition.templates import fill, template_fields
from avlab_core.kinds.registry import BLOCK_KINDS

__all__ = [
    "BadForm",
    "Built",
    "DefinitionError",
    "PatternFiles",
    "Unfit",
    "build",
    "from_form",
    "layout",
    "load_data",
    "pattern_files",
    "same",
    "to_form",
    "to_yaml",
]


def _literal_options(annotation: Any) -> tuple[str, ...]:
    """Return the strings of the Literal in an annotation (through unions), in order."""
    if typing.get_origin(annotation) is typing.Literal:
        return tuple(str(a) for a in typing.get_args(annotation))
    return tuple(o for arg in typing.get_args(annotation) for o in _literal_options(arg))


def _options(model: Any, name: str) -> tuple[str, ...]:
    return _literal_options(model.model_fields[name].annotation)


# --- the fields -----------------------------------------------------------------------------


def _subs(*fields: tuple[str | Path, str, Scalar]) -> tuple[Sub, ...]:
    return tuple(Sub((p,) if isinstance(p, str) else p, label, c) for p, label, c in fields)


IDS, LINES, LEVELS = Items(), Items(sep="\n"), Items(pairs=True)
TEXT, LONG, WHOLE, NUMBER, FLAG = Text(), Text("long"), Number(whole=True), Number(), Flag()


def _choice(options: Sequence[str]) -> Text:
    return Text("choice", tuple(options))


_QUESTION = _subs(
    ("id", "id", TEXT),
    ("type", "type", _choice(_options(Question, "type"))),
    ("text", "text", TEXT),
    ("required", "required", FLAG),
    ("min", "min", NUMBER),
    ("max", "max", NUMBER),
    ("min_label", "min_label", TEXT),
    ("max_label", "max_label", TEXT),
    ("options", "options (id=label, ...)", Options()),
)
# A trial written out: listed trials, practice, catch trials; a pair's side is one too.
_TRIAL = _subs(
    ("id", "id", TEXT),
    ("levels", "levels (factor=level, ...)", LEVELS),
    ("context", "context clips (played first)", IDS),
    ("target", "target clip", TEXT),
    ("catch", "catch: the answer expected", TEXT),
)
_SIDE = tuple(
    Sub(("stimuli", side, *sub.path), f"{name} {sub.label}", sub.codec)
    for side, name in ((0, "A"), (1, "B"))
    for sub in _subs(
        ("id", "id", TEXT),
        ("condition", "condition", TEXT),
        ("levels", "levels", LEVELS),
        ("context", "context", IDS),
        ("target", "target", TEXT),
    )
)
_FILES = _subs(
    ("for_each", "for each level of (factors)", IDS),
    ("video", "video file", TEXT),
    ("audio", "audio file", TEXT),
    ("track", "talking-head track file", TEXT),
    (("say", "text"), "say: text avlab speaks", TEXT),
    (("say", "voice"), "say: voice", TEXT),
    (("say", "variant"), "say: variant", TEXT),
    (("say", "process"), "say: process", TEXT),
    (("speak", "text"), "speak: text the head says", TEXT),
    (("speak", "emotion"), "speak: emotion", TEXT),
    (("speak", "intensity"), "speak: intensity (%)", NUMBER),
    (("speak", "voice"), "speak: voice", TEXT),
    (("speak", "seed"), "speak: seed", WHOLE),
)
_OUTCOME = _subs(
    ("message", "message", LONG), ("code", "code", TEXT), ("redirect_url", "redirect_url", TEXT)
)

# The top-level keys the form shows, with their labels and codecs (the rest is kept).
STUDY_FIELDS: dict[str, tuple[str, Codec]] = {
    "slug": ("Slug (lower case, in URLs and exports)", TEXT),
    "title": ("Title", TEXT),
    "language": (
        "Language of the participant pages",
        _choice(_options(DefinitionSpec, "language")),
    ),
    "consent": ("Consent text", LONG),
    "demographics": ("Demographic questions", Record(_QUESTION, many=True)),
    "factors": (
        "Factors and their levels",
        Record(
            _subs(
                ("role", "role", _choice(_options(Factor, "role"))),
                ("levels", "levels (a, b, c)", IDS),
            ),
            keyed="factor",
        ),
    ),
    "media": ("Clips: the naming pattern and its files", Record(_FILES, keyed="clip id")),
    "block_order": ("Block order", _choice(_options(DefinitionSpec, "block_order"))),
    "exclusions": ("Exclusion rules", Record(_subs(("rule", "rule", TEXT)), many=True)),
    "completion": ("Completion page", Record(_OUTCOME)),
    "screen_out": ("Screen-out page (hearing check, requirements)", Record(_OUTCOME)),
    "timed_out": ("Time-over page", Record(_OUTCOME)),
    "requirements": (
        "Requirements",
        Record(
            _subs(
                ("fullscreen", "fullscreen", FLAG),
                (("min_viewport", "width"), "min window width (px)", WHOLE),
                (("min_viewport", "height"), "min window height (px)", WHOLE),
                ("devices", "devices (desktop, phone, tablet)", IDS),
                ("audio_output", "sound output needed", FLAG),
                ("time_limit_minutes", "time limit (minutes)", WHOLE),
                ("show_time_left", "show the time left", FLAG),
                ("min_mbps", "min download speed (Mb/s)", NUMBER),
                (
                    "slow_connection",
                    "below it",
                    _choice(_options(Requirements, "slow_connection")),
                ),
                (
                    ("viewing_distance", "method"),
                    "viewing distance: method",
                    _choice(_options(ViewingDistance, "method")),
                ),
                (("viewing_distance", "repetitions"), "blind-spot sweeps", WHOLE),
                (
                    ("viewing_distance", "video_width_deg"),
                    "clip width (degrees of visual angle)",
                    NUMBER,
                ),
            )
        ),
    ),
    "head_name": ("What screen readers call the talking head", TEXT),
    "quota": ("Quota (participants)", WHOLE),
}

_ORDER = Record(
    _subs(
        ("shuffle", "shuffle", FLAG),
        ("max_run", "max in a row (factor=n, ...)", Items(pairs=True, whole=True)),
    )
)
_ANSWER = Record(
    _subs(
        ("allowed", "answer allowed", _choice(_options(AnswerRules, "allowed"))),
        ("replays", "replays", WHOLE),
        ("time_limit_s", "time limit (s)", NUMBER),
    )
)
_FACTORIAL = Record(
    _subs(
        ("factorial", "factorial of (factors)", IDS),
        ("id", "trial id pattern", TEXT),
        ("context", "context clip patterns (played first)", IDS),
        ("target", "target clip pattern", TEXT),
    )
)


def _block_fields(model: Any) -> dict[str, tuple[str, Codec]]:
    """Return the block keys the form shows for a kind's block model (the keys it declares
    of those below): a new kind gets the fields it shares with the others, the rest kept."""
    known: dict[str, tuple[str, Codec]] = {
        "id": ("Block id", TEXT),
        "kind": ("Kind", _choice(tuple(BLOCK_KINDS))),
        "title": ("Title", TEXT),
        "instructions": ("Instructions", LONG),
        "prompt": ("Prompt (the question on each trial)", TEXT),
        "test": ("Test", _choice(_options(model, "test") if "test" in model.model_fields else ())),
        "calibration": ("Set the volume first", FLAG),
        "pass_score": ("Right answers to pass", WHOLE),
        "attempts": ("Attempts", WHOLE),
        "on_fail": (
            "Who fails",
            _choice(_options(model, "on_fail") if "on_fail" in model.model_fields else ()),
        ),
        "seed": ("Seed (the same sounds for everyone)", WHOLE),
        "choices": (
            "Choices",
            Record(_subs(("id", "id", TEXT), ("label", "label", TEXT), ("key", "key", TEXT)), True),
        ),
        "choice_order": (
            "Choice order",
            _choice(
                _options(model, "choice_order") if "choice_order" in model.model_fields else ()
            ),
        ),
        "scale": (
            "Scale",
            Record(
                _subs(
                    ("points", "points", WHOLE),
                    ("first", "first point", WHOLE),
                    ("labels", "labels (one per line, lowest first)", LINES),
                )
            ),
        ),
        "slider": (
            "Slider",
            Record(
                _subs(
                    ("min", "min", NUMBER),
                    ("max", "max", NUMBER),
                    ("step", "step", NUMBER),
                    ("min_label", "min label", TEXT),
                    ("max_label", "max label", TEXT),
                )
            ),
        ),
        "reference": ("Reference clip pattern (comparison)", TEXT),
        "conditions": ("Conditions (a, b)", IDS),
        "pairs": (
            "Pairs",
            Record(_subs(("id", "id", TEXT), ("levels", "levels", LEVELS)) + _SIDE, many=True),
        ),
        "ab_order": (
            "A/B order",
            _choice(_options(model, "ab_order") if "ab_order" in model.model_fields else ()),
        ),
        "questions": ("Questions", Record(_QUESTION, many=True)),
        "feedback": ("Practice feedback: the factor of the right answer", TEXT),
        "practice": ("Practice trials", Record(_TRIAL, many=True)),
        "trials": ("Trials", Trials(_FACTORIAL, Record(_TRIAL, many=True))),
        "catch": ("Catch trials", Record(_TRIAL, many=True)),
        "order": ("Order", _ORDER),
        "breaks": ("Breaks", Record(_subs(("every", "a pause after every n trials", WHOLE)))),
        "answer": ("Answer rules", _ANSWER),
    }
    fields = {"id": None, "kind": None, **model.model_fields}
    if fields.get("trials") is not None and fields["trials"].annotation is int:
        known["trials"] = ("Trials per test and attempt", WHOLE)  # the hearing check's
    return {key: known[key] for key in fields if key in known}


def _fields_of_kind(kind: Any) -> dict[str, tuple[str, Codec]]:
    found = BLOCK_KINDS.get(kind) if isinstance(kind, str) else None
    # A kind not registered: what every block has, the rest kept.
    return _block_fields(BlockBase if found is None else found.block_model)


# --- form <-> data --------------------------------------------------------------------------


def _section(data: Mapping[str, Any], fields: Mapping[str, tuple[str, Codec]]) -> dict[str, Any]:
    """Return ``{fields, kept}``: each key the form can say exactly as its value, else kept."""
    values: dict[str, Any] = {}
    kept: dict[str, str] = {}
    for key, value in data.items():
        codec = fields.get(key, (None, None))[1] if isinstance(key, str) else None
        if codec is not None:
            try:
                encoded = codec.encode(value)
                if same(codec.decode(encoded), value):
                    values[key] = encoded
                    continue
            except (Unfit, BadForm):
                pass
        kept[str(key)] = to_yaml({key: value})
    return {"fields": values, "kept": kept}


def _unsection(
    section: Any, fields: Mapping[str, tuple[str, Codec]], order: Sequence[str]
) -> dict[str, Any]:
    """Return the data of a section: its fields' values and its kept YAML, in ``order``."""
    if not isinstance(section, Mapping):
        raise BadForm("a section must be an object with fields and kept")
    values, kept = section.get("fields", {}), section.get("kept", {})
    if not isinstance(values, Mapping) or not isinstance(kept, Mapping):
        raise BadForm("fields and kept must be objects")
    out: dict[str, Any] = {}
    for key in dict.fromkeys([*order, *values, *kept]):
        if key in kept:
            try:
                loaded = load_data(str(kept[key]))
            except DefinitionError as exc:
                raise BadForm(f"the YAML kept for {key} does not load") from exc
            if key in loaded:
                out[key] = loaded[key]
        elif key in values and key in fields and values[key] != "":
            value = fields[key][1].decode(values[key])
            if value is not MISSING:
                out[key] = value
    return out


def to_form(data: Mapping[str, Any]) -> dict[str, Any]:
    """Return the builder's form for the data of a definition (what ``load_data`` gives)."""
    rest = {k: v for k, v in data.items() if k != "blocks"}
    study = _section(rest, STUDY_FIELDS)
    blocks = data.get("blocks", MISSING)
    if blocks is MISSING:
        form_blocks: list[dict[str, Any]] | None = []
    elif type(blocks) is list and blocks and all(type(b) is dict for b in blocks):
        form_blocks = [_section(b, _fields_of_kind(b.get("kind"))) for b in blocks]
    else:
        form_blocks = None  # not a list of blocks: kept whole
        study["kept"]["blocks"] = to_yaml({"blocks": blocks})
    return {"study": study, "blocks": form_blocks or []}


_STUDY_ORDER = tuple(DefinitionSpec.model_fields)


def from_form(form: Any) -> dict[str, Any]:
    """Return the data of a definition from the builder's form (BadForm if it is malformed)."""
    if not isinstance(form, Mapping):
        raise BadForm("the form must be an object")
    data = _unsection(form.get("study", {}), STUDY_FIELDS, _STUDY_ORDER)
    blocks = form.get("blocks", [])
    if not isinstance(blocks, list):
        raise BadForm("blocks must be a list")
    built = []
    for block in blocks:
        kind = block.get("fields", {}).get("kind") if isinstance(block, Mapping) else None
        if kind is None and isinstance(block, Mapping):
            kind = load_data(str(block.get("kept", {}).get("kind", "{}"))).get("kind")
        fields = _fields_of_kind(kind)
        model = BLOCK_KINDS[kind].block_model if kind in BLOCK_KINDS else None
        built.append(
            _unsection(block, fields, ("id", "kind", *(model.model_fields if model else ())))
        )
    if built:
        ordered = {}
        for key in dict.fromkeys([*_STUDY_ORDER, *data]):
            if key == "blocks":
                ordered["blocks"] = built
            elif key in data:
                ordered[key] = data[key]
        data = ordered
    return data


# --- the layout the script renders ----------------------------------------------------------


def _describe(key: str, label: str, codec: Codec) -> dict[str, Any]:
    out: dict[str, Any] = {"key": key, "label": label, "widget": codec.widget}
    if isinstance(codec, Text) and codec.options:
        out["options"] = list(codec.options)
    if isinstance(codec, Record):
        out["subs"] = [_describe(s.name, s.label, s.codec) for s in codec.subs]
        if codec.keyed:
            out["subs"].insert(0, {"key": "name", "label": codec.keyed, "widget": "text"})
    if isinstance(codec, Trials):
        out["factorial"] = _describe("factorial", "factorial", codec.factorial)["subs"]
        out["subs"] = _describe("rows", "listed", codec.listed)["subs"]
    return out


def layout() -> dict[str, Any]:
    """Return the fields of the form: the study's, and each registered kind's block fields."""
    return {
        "study": [_describe(k, label, c) for k, (label, c) in STUDY_FIELDS.items()],
        "kinds": {
            name: [
                _describe(k, label, c) for k, (label, c) in _block_fields(kind.block_model).items()
            ]
            for name, kind in BLOCK_KINDS.items()
        },
    }


# --- the files a clip pattern needs --------------------------------------------------------

_FILE_KEYS = ("video", "audio", "track")


@dataclass(frozen=True)
class PatternFiles:
    """The file names one clip entry of ``media`` needs (none when avlab makes its clips)."""

    clip: str
    files: tuple[str, ...]
    made: bool
    problem: str | None = None


def pattern_files(data: Mapping[str, Any], shown: int = 200) -> list[PatternFiles]:
    """Return, for each entry of ``media``, every file name it needs: its templates filled
    with each combination of the levels of its ``for_each`` factors (at most ``shown``)."""
    media, factors = data.get("media"), data.get("factors")
    if not isinstance(media, Mapping):
        return []
    factors = factors if isinstance(factors, Mapping) else {}
    out = []
    for clip, spec in media.items():
        if not isinstance(spec, Mapping):
            continue
        made = "say" in spec or "speak" in spec
        names = [n for n in spec.get("for_each") or [] if isinstance(n, str)]
        templates = [spec[k] for k in _FILE_KEYS if isinstance(spec.get(k), str)]
        used = {f for t in [str(clip), *templates] for f in _fields(t)}
        missing = sorted(used - set(names)) or [
            n for n in names if not isinstance(factors.get(n), Mapping)
        ]
        if missing:
            out.append(PatternFiles(str(clip), (), made, f"names no factor: {', '.join(missing)}"))
            continue
        level_lists = [list(factors[n].get("levels") or []) for n in names]
        files: list[str] = []
        for combo in itertools.islice(itertools.product(*level_lists), shown):
            levels = dict(zip(names, map(str, combo), strict=True))
            files.extend(fill(t, levels) for t in templates)
        out.append(PatternFiles(str(clip), () if made else tuple(dict.fromkeys(files)), made))
    return out


def _fields(template: str) -> list[str]:
    try:
        return template_fields(template)
    except ValueError:
        return []


@dataclass(frozen=True)
class Built:
    """What the builder shows for a form: the YAML, its files per pattern, its problems."""

    yaml: str
    data: dict[str, Any]
    files: list[PatternFiles] = field(default_factory=list)


def build(form: Any, check: Callable[[str], list[Issue]]) -> tuple[Built, list[Issue]]:
    """Return the YAML of a form with the files its patterns need, and the problems
    ``check`` finds in it (the definition loader's, in plain words)."""
    data = from_form(form)
    text = to_yaml(data)
    return Built(text, data, pattern_files(data)), check(text)
