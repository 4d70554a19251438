"""Experiment definitions: YAML text -> a validated, fully expanded, immutable ``Definition``.

Pure: no Flask, no database. The schema is written as pydantic models (``extra="forbid"``, so a
misspelt key is an error, not a silent default); cross-references (clips named by trials,
factors named by templates and constraints) are checked after parsing. Every problem becomes an
``Issue`` that names the field by its path and the line of the YAML file it came from, and all
problems are reported at once.

Templates: in ``trials.factorial`` blocks and in ``media`` entries with ``for_each``, ``{name}``
is replaced by the level of factor ``name``; the full factorial of the named factors is built in
the order the factors and their levels are declared.
"""

from __future__ import annotations

import itertools
import re
import string
from collections.abc import Callable, Container, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    field_validator,
)
from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedMap, CommentedSeq
from ruamel.yaml.error import MarkedYAMLError
from ruamel.yaml.nodes import MappingNode, Node, SequenceNode

SLUG_PATTERN = r"^[a-z0-9][a-z0-9_-]{0,62}$"
ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$"
LANGUAGES = ("en", "sv")

Ident = Annotated[str, Field(pattern=ID_PATTERN)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# --- questions (demographics and questionnaire blocks) ------------------------------------


class Option(_Model):
    """One option of a ``choice`` question."""

    id: Ident
    label: str


class Question(_Model):
    """A question: demographic, or one item of a questionnaire block."""

    id: Ident
    type: Literal["yes_no", "scale", "text", "number", "choice"]
    text: str
    required: bool = True
    options: tuple[Option, ...] = ()
    min: float | None = None
    max: float | None = None
    min_label: str | None = None
    max_label: str | None = None

    def problems(self) -> Iterator[tuple[tuple[Any, ...], str]]:
        """Yield (relative path, message) for settings that do not fit the question type."""
        if self.type == "choice" and len(self.options) < 2:
            yield ("options",), "a choice question needs at least 2 options"
        if self.type != "choice" and self.options:
            yield ("options",), f"options are only for type choice, not {self.type}"
        if self.type == "scale" and (self.min is None or self.max is None):
            yield ("min" if self.min is None else "max",), "a scale question needs min and max"
        if self.min is not None and self.max is not None and self.min >= self.max:
            yield ("max",), f"max ({self.max:g}) must be greater than min ({self.min:g})"
        if self.type == "scale":
            # A scale's answers are its whole points, so fractional bounds leave no valid answer
            # at the ends (and none at all for e.g. 1.2..1.8).
            for name in ("min", "max"):
                bound = getattr(self, name)
                if bound is not None and bound != int(bound):
                    yield (name,), f"a scale's {name} must be a whole number, not {bound:g}"
        yield from _duplicates([o.id for o in self.options], ("options",), "option id")


DEFAULT_DEMOGRAPHICS: tuple[Question, ...] = (
    Question(id="age", type="number", text="Age", min=1, max=120),
    Question(
        id="gender",
        type="choice",
        text="Gender",
        options=(
            Option(id="female", label="Female"),
            Option(id="male", label="Male"),
            Option(id="other", label="Other"),
            Option(id="no_answer", label="Prefer not to say"),
        ),
    ),
    Question(id="native_language", type="text", text="Native language"),
)


# --- factors, media ------------------------------------------------------------------------


class Factor(_Model):
    """A factor of the design and its levels; ``role`` tells the analysis what it is."""

    role: Literal["audio", "visual", "context"] | None = None
    levels: tuple[Ident, ...] = Field(min_length=1)


class ClipSpec(_Model):
    """A clip of the library as written: files, optionally templated over factors."""

    video: str | None = None
    audio: str | None = None
    track: str | None = None
    for_each: tuple[str, ...] = ()

    def problems(self) -> Iterator[tuple[tuple[Any, ...], str]]:
        """Yield (relative path, message) when the file combination is not a clip type."""
        if self.track is not None and (self.audio is None or self.video is not None):
            yield ("track",), "a talking-head clip needs `track` and `audio` and no `video`"
        if self.track is None and self.video is None and self.audio is None:
            yield (), "a clip needs `video`, `audio`, `video` + `audio`, or `track` + `audio`"


# --- trials ----------------------------------------------------------------------------------


class TrialSpec(_Model):
    """A trial listed one by one: its id, factor levels and the clips it plays."""

    id: Ident
    levels: dict[str, str] = Field(default_factory=dict)
    context: tuple[str, ...] = ()
    target: str


class FactorialSpec(_Model):
    """Trials built as the full factorial of the named factors, from templates."""

    factorial: tuple[str, ...] = Field(min_length=1)
    id: str
    context: tuple[str, ...] = ()
    target: str


class Order(_Model):
    """How a block's trials are ordered for each participant."""

    shuffle: bool = True
    max_run: dict[str, Annotated[int, Field(ge=1)]] = Field(default_factory=dict)


class AnswerRules(_Model):
    """When answering is allowed, how often a clip may be replayed, and an optional limit."""

    allowed: Literal["after_target", "any_time"] = "after_target"
    replays: Annotated[int, Field(ge=0)] = 0
    time_limit_s: Annotated[float, Field(gt=0)] | None = None


class Choice(_Model):
    """One response option of a forced-choice block."""

    id: Ident
    label: str
    key: Annotated[str, Field(min_length=1, max_length=1)] | None = None


class _BlockBase(_Model):
    id: Ident
    title: str | None = None
    instructions: str | None = None


def _trials_form(value: Any) -> str:
    return "factorial" if isinstance(value, Mapping | FactorialSpec) else "listed"


# The two forms of ``trials`` are told apart by what was written (a mapping or a list), so a
# mistake is reported against that form only, not against both members of the union.
TrialsSpec = Annotated[
    Annotated[FactorialSpec, Tag("factorial")] | Annotated[tuple[TrialSpec, ...], Tag("listed")],
    Discriminator(_trials_form),
]


class ForcedChoiceBlock(_BlockBase):
    """Identification: play context clips then the target, choose one label."""

    kind: Literal["forced_choice"]
    prompt: str | None = None
    choices: tuple[Choice, ...] = Field(min_length=2)
    choice_order: Literal["fixed", "counterbalanced"] = "fixed"
    practice: tuple[TrialSpec, ...] = ()
    trials: TrialsSpec
    order: Order = Order()
    answer: AnswerRules = AnswerRules()


class Stimulus(_Model):
    """One side of a pair: the clips it plays and the condition it stands for."""

    id: Ident
    condition: str
    levels: dict[str, str] = Field(default_factory=dict)
    context: tuple[str, ...] = ()
    target: str


class Pair(_Model):
    """Two stimuli compared in one pairwise trial."""

    id: Ident
    levels: dict[str, str] = Field(default_factory=dict)
    stimuli: tuple[Stimulus, Stimulus]


class PairwiseBlock(_BlockBase):
    """Preference: play stimulus A and stimulus B, say which is preferred."""

    kind: Literal["pairwise"]
    prompt: str | None = None
    conditions: tuple[Ident, ...] = Field(min_length=2)
    pairs: tuple[Pair, ...] = Field(min_length=1)
    order: Order = Order()
    ab_order: Literal["balanced", "fixed"] = "balanced"
    answer: AnswerRules = AnswerRules()


class QuestionnaireBlock(_BlockBase):
    """Questions asked on one page (yes/no, scale, free text...)."""

    kind: Literal["questionnaire"]
    questions: tuple[Question, ...] = Field(min_length=1)


BlockSpec = Annotated[
    ForcedChoiceBlock | PairwiseBlock | QuestionnaireBlock, Field(discriminator="kind")
]


class ExclusionRule(_Model):
    """A rule the analysis applies to the playback log of each trial."""

    rule: Literal[
        "target_not_played_to_end",
        "autoplay_blocked",
        "media_error",
        "stalls_over",
        "onset_lag_over",
    ]
    max: Annotated[float, Field(ge=0)] | None = None


class ParticipantList(_Model):
    """A between-participant list: the blocks its participants run."""

    id: Ident
    blocks: tuple[str, ...] = ()


class Completion(_Model):
    """What the completion page shows; ``code`` is for recruiting services."""

    message: str | None = None
    code: str | None = None
    redirect_url: Annotated[str, Field(pattern=r"^https?://")] | None = None


class DefinitionSpec(_Model):
    """The whole file as written."""

    slug: Annotated[str, Field(pattern=SLUG_PATTERN)]
    title: str = Field(min_length=1)
    language: Literal["en", "sv"] = "en"
    consent: str = Field(min_length=1)
    demographics: tuple[Question, ...] = DEFAULT_DEMOGRAPHICS
    factors: dict[Ident, Factor] = Field(default_factory=dict)
    media: dict[str, ClipSpec] = Field(default_factory=dict)
    blocks: tuple[BlockSpec, ...] = Field(min_length=1)
    block_order: Literal["fixed", "counterbalanced"] = "fixed"
    lists: tuple[ParticipantList, ...] = ()
    exclusions: tuple[ExclusionRule, ...] = ()
    completion: Completion = Completion()
    quota: Annotated[int, Field(ge=1)] | None = None

    @field_validator("consent")
    @classmethod
    def _consent_not_blank(cls, value: str) -> str:
        if not value.strip():
            raise ValueError("the consent text must not be empty")
        return value


# --- the expanded definition that the rest of avlab uses ---------------------------------


@dataclass(frozen=True)
class Clip:
    """A clip of the library, templates resolved: the files, relative to the definition."""

    id: str
    video: str | None = None
    audio: str | None = None
    track: str | None = None

    @property
    def clip_type(self) -> str:
        """Return ``video``, ``audio``, ``muxed`` (video + audio to mux) or ``head``."""
        if self.track:
            return "head"
        if self.video and self.audio:
            return "muxed"
        return "video" if self.video else "audio"


@dataclass(frozen=True)
class Trial:
    """One trial of a block as every participant may see it (order aside).

    For a forced-choice trial ``context`` and ``target`` name clips; for a pairwise trial
    ``stimuli`` holds the two sides; for a question ``question`` holds the item.
    """

    id: str
    block: str
    kind: str
    practice: bool = False
    levels: Mapping[str, str] = field(default_factory=dict)
    context: tuple[str, ...] = ()
    target: str | None = None
    stimuli: tuple[Stimulus, ...] = ()
    question: Question | None = None


@dataclass(frozen=True)
class Definition:
    """A validated definition: the spec as written plus its expanded clips and trials."""

    spec: DefinitionSpec
    clips: Mapping[str, Clip]
    trials: Mapping[str, tuple[Trial, ...]]  # block id -> trials in definition order
    source: str  # the YAML text, kept verbatim for the export and for re-import

    @property
    def slug(self) -> str:
        """Return the experiment's slug."""
        return self.spec.slug

    @property
    def factor_names(self) -> tuple[str, ...]:
        """Return the declared factors in declaration order (the export's factor columns)."""
        return tuple(self.spec.factors)

    def block(self, block_id: str) -> ForcedChoiceBlock | PairwiseBlock | QuestionnaireBlock:
        """Return the block with this id (KeyError if there is none)."""
        for block in self.spec.blocks:
            if block.id == block_id:
                return block
        raise KeyError(block_id)

    def trial(self, block_id: str, trial_id: str) -> Trial:
        """Return one trial of a block (KeyError if there is none)."""
        for trial in self.trials[block_id]:
            if trial.id == trial_id:
                return trial
        raise KeyError(f"{block_id}/{trial_id}")

    def list_ids(self) -> tuple[str, ...]:
        """Return the participant lists (one list ``main`` when the definition declares none)."""
        return tuple(lst.id for lst in self.spec.lists) or ("main",)

    def blocks_of_list(self, list_id: str) -> tuple[str, ...]:
        """Return the block ids a participant of this list runs, in definition order."""
        all_blocks = tuple(b.id for b in self.spec.blocks)
        for lst in self.spec.lists:
            if lst.id == list_id:
                return tuple(b for b in all_blocks if b in lst.blocks) if lst.blocks else all_blocks
        if list_id == "main" and not self.spec.lists:
            return all_blocks
        raise KeyError(list_id)

    def clips_of(self, trial: Trial) -> tuple[str, ...]:
        """Return every clip id a trial plays, in playing order."""
        if trial.stimuli:
            return tuple(c for s in trial.stimuli for c in (*s.context, s.target))
        return (*trial.context, trial.target) if trial.target else ()


# --- errors --------------------------------------------------------------------------------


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


# --- loading -------------------------------------------------------------------------------

Report = Callable[[tuple[Any, ...], str], None]

# Discriminator tags that pydantic puts into an error's location after ``blocks[i]`` and after
# ``blocks[i].trials``; they are not part of what the author wrote.
_BLOCK_TAGS = ("forced_choice", "pairwise", "questionnaire")
_TRIALS_TAGS = ("factorial", "listed")
_RECURSIVE_ALIAS = "an alias (*name) refers to a mapping or list that contains it"


def load_definition(text: str, *, filename: str = "experiment.yaml") -> Definition:
    """Parse, validate and expand a YAML definition; raise DefinitionError naming every problem.

    :param text: the YAML text.
    :param filename: used in messages only.
    """
    try:
        root = YAML(typ="rt", pure=True).compose(text)
        # Duplicate keys are found on the node tree (all of them, with their paths), so the
        # loader may keep one value and the rest of the file is still checked.
        loader = YAML(typ="rt", pure=True)
        loader.allow_duplicate_keys = True
        data = loader.load(text)
    except MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        raise DefinitionError(
            [Issue("", line, f"not valid YAML: {exc.problem}")], filename
        ) from None
    if not isinstance(data, CommentedMap):
        raise DefinitionError([Issue("", 1, "the definition must be a mapping of keys")], filename)
    issues = list(_duplicate_keys(root, ()))
    if any(issue.message == _RECURSIVE_ALIAS for issue in issues):
        raise DefinitionError(issues, filename)  # the data cannot be walked, so stop here
    try:
        spec = DefinitionSpec.model_validate(_plain(data))
    except ValidationError as exc:
        raise DefinitionError(issues + _issues_from_pydantic(exc, data), filename) from None

    def report(path: tuple[Any, ...], message: str) -> None:
        issues.append(Issue(_format_path(path), _line_of(data, path), message))

    clips, unresolved = _expand_media(spec, report)
    expanded = _expand_trials(spec, report)
    _check(spec, _ClipIndex(clips, unresolved), expanded, report)
    if issues:
        raise DefinitionError(issues, filename)
    trials = {block.id: ts for block, ts in zip(spec.blocks, expanded, strict=True)}
    return Definition(spec=spec, clips=clips, trials=trials, source=text)


def _duplicate_keys(
    node: Node | None, path: tuple[Any, ...], ancestors: frozenset[int] = frozenset()
) -> Iterator[Issue]:
    """Yield an issue for every key that appears twice in one mapping of the node tree.

    An alias inside the node it refers to (``a: &x [*x]``) is reported too and not followed.
    """
    if node is not None and id(node) in ancestors:
        yield Issue(_format_path(path), node.start_mark.line + 1, _RECURSIVE_ALIAS)
        return
    ancestors = ancestors | {id(node)}
    if isinstance(node, MappingNode):
        first_line: dict[Any, int] = {}
        for key_node, value_node in node.value:
            key = key_node.value
            line = key_node.start_mark.line + 1
            if isinstance(key, str) and key in first_line:
                yield Issue(
                    _format_path(path + (key,)),
                    line,
                    f"key {key!r} appears twice in this mapping (first on line {first_line[key]})",
                )
            elif isinstance(key, str):
                first_line[key] = line
            yield from _duplicate_keys(value_node, path + (key,), ancestors)
    elif isinstance(node, SequenceNode):
        for i, item in enumerate(node.value):
            yield from _duplicate_keys(item, path + (i,), ancestors)


def _plain(node: Any) -> Any:
    """Turn ruamel's round-trip containers into plain dicts/lists for pydantic."""
    if isinstance(node, CommentedMap):
        return {str(k): _plain(v) for k, v in node.items()}
    if isinstance(node, CommentedSeq):
        return [_plain(v) for v in node]
    return node


def _author_path(loc: tuple[Any, ...]) -> tuple[Any, ...]:
    """Drop the discriminator tags from a pydantic location, leaving the path as written."""
    path = list(loc)
    if len(path) > 2 and path[0] == "blocks" and path[2] in _BLOCK_TAGS:
        del path[2]
        if len(path) > 3 and path[2] == "trials" and path[3] in _TRIALS_TAGS:
            del path[3]
    return tuple(path)


def _issues_from_pydantic(exc: ValidationError, data: CommentedMap) -> list[Issue]:
    errors = [(_author_path(error["loc"]), error) for error in exc.errors()]
    issues = []
    for path, error in errors:
        # pydantic counts only the items that validated, so one bad item also makes its list
        # "too short"; that second message would be false, so it is dropped.
        if error["type"] == "too_short" and any(
            other[: len(path)] == path and len(other) > len(path) for other, _ in errors
        ):
            continue
        path, message = _message_of(path, error)
        issues.append(Issue(_format_path(path), _line_of(data, path), message))
    return issues


def _message_of(path: tuple[Any, ...], error: Any) -> tuple[tuple[Any, ...], str]:
    """Return the path and an author-facing message for one pydantic error."""
    kind, last = error["type"], (path[-1] if path else None)
    in_pair = len(path) >= 2 and path[-2] == "stimuli" and isinstance(last, int)
    if (kind == "missing" and in_pair) or (kind == "too_long" and last == "stimuli"):
        return (path[:-1] if in_pair else path), "a pair needs exactly 2 stimuli"
    if kind == "extra_forbidden":
        return path, "unknown key (misspelt, or not allowed here)"
    if kind == "missing":
        return path, "required, but missing"
    if kind == "union_tag_invalid":
        return path, "kind must be one of forced_choice, pairwise, questionnaire"
    if kind == "union_tag_not_found":
        return path, "a block needs `kind` (forced_choice, pairwise or questionnaire)"
    if kind == "string_pattern_mismatch" and last == "slug":
        return path, "the slug must be lower-case letters, digits, '-' or '_' (at most 63)"
    if kind == "string_pattern_mismatch" and last == "redirect_url":
        return path, "the redirect_url must start with http:// or https://"
    if kind == "string_pattern_mismatch":
        return path, "an id must be letters, digits, '.', '-' or '_' and start with a letter/digit"
    if kind == "string_type":
        return path, 'must be text (write a number or yes/no in quotes, e.g. "1")'
    if kind == "value_error":
        return path, str(error["ctx"]["error"])
    if kind == "too_short":
        least, found = error["ctx"]["min_length"], error["ctx"]["actual_length"]
        return path, f"needs at least {least} {'entry' if least == 1 else 'entries'}, not {found}"
    return path, error["msg"]


def _format_path(path: Sequence[Any]) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _line_of(data: Any, path: Sequence[Any]) -> int | None:
    """Return the 1-based line of the deepest node of ``path`` that exists in the YAML."""
    node, line = data, (data.lc.line + 1 if hasattr(data, "lc") else None)
    for part in path:
        if isinstance(node, CommentedMap) and part in node:
            line = node.lc.key(part)[0] + 1
            node = node[part]
        elif isinstance(node, CommentedSeq) and isinstance(part, int) and part < len(node):
            line = node.lc.item(part)[0] + 1
            node = node[part]
        else:
            break
    return line


def _template_fields(template: str) -> list[str]:
    return [name for _, name, _, _ in string.Formatter().parse(template) if name is not None]


def _template_pattern(template: str) -> re.Pattern[str]:
    """Return a regex matching every string the template can produce."""
    parts = string.Formatter().parse(template)
    return re.compile(
        "".join(re.escape(text) + (".+" if name is not None else "") for text, name, _, _ in parts)
    )


def _fill(template: str, levels: Mapping[str, str]) -> str:
    return template.format_map(dict(levels))


def _factorial(spec: DefinitionSpec, names: Sequence[str]) -> Iterator[dict[str, str]]:
    for combo in itertools.product(*(spec.factors[n].levels for n in names)):
        yield dict(zip(names, combo, strict=True))


@dataclass(frozen=True)
class _ClipIndex:
    """The clips of the library, plus the templated entries that could not be expanded.

    A reference that an unexpanded entry would have produced is not reported again: the one
    mistake is already reported at the media entry.
    """

    clips: Mapping[str, Clip]
    unresolved: Sequence[re.Pattern[str]]

    def __contains__(self, clip_id: object) -> bool:
        return clip_id in self.clips or any(
            isinstance(clip_id, str) and p.fullmatch(clip_id) for p in self.unresolved
        )


def _expand_media(
    spec: DefinitionSpec, report: Report
) -> tuple[dict[str, Clip], list[re.Pattern[str]]]:
    clips: dict[str, Clip] = {}
    unresolved: list[re.Pattern[str]] = []
    for clip_id, clip in spec.media.items():
        path = ("media", clip_id)
        for rel, message in clip.problems():
            report(path + rel, message)
        unknown = [f for f in clip.for_each if f not in spec.factors]
        if unknown:
            report(path + ("for_each",), f"unknown factor(s) {', '.join(unknown)}")
            unresolved.append(_template_pattern(clip_id))
            continue
        templated = [clip_id, clip.video or "", clip.audio or "", clip.track or ""]
        missing = {f for t in templated for f in _template_fields(t)} - set(clip.for_each)
        if missing:
            report(path, f"template names {', '.join(sorted(missing))}, not listed in for_each")
            unresolved.append(_template_pattern(clip_id))
            continue
        for levels in _factorial(spec, clip.for_each) if clip.for_each else [{}]:
            cid = _fill(clip_id, levels)
            if not re.match(ID_PATTERN, cid):
                report(path, f"clip id {cid!r} is not a valid id")
                break
            if cid in clips:
                report(path, f"clip id {cid!r} is defined twice")
            clips[cid] = Clip(
                id=cid,
                video=_fill(clip.video, levels) if clip.video else None,
                audio=_fill(clip.audio, levels) if clip.audio else None,
                track=_fill(clip.track, levels) if clip.track else None,
            )
    return clips, unresolved


def _expand_trials(spec: DefinitionSpec, report: Report) -> list[tuple[Trial, ...]]:
    """Return each block's trials, in block order (a list: block ids may repeat by mistake)."""
    out: list[tuple[Trial, ...]] = []
    for b, block in enumerate(spec.blocks):
        trials: list[Trial] = []
        if isinstance(block, ForcedChoiceBlock):
            for t in block.practice:
                trials.append(_listed_trial(block, t, practice=True))
            if isinstance(block.trials, FactorialSpec):
                trials.extend(_factorial_trials(spec, block, ("blocks", b, "trials"), report))
            else:
                trials.extend(_listed_trial(block, t, practice=False) for t in block.trials)
        elif isinstance(block, PairwiseBlock):
            for pair in block.pairs:
                trials.append(
                    Trial(
                        id=pair.id,
                        block=block.id,
                        kind="pairwise",
                        levels=dict(pair.levels),
                        stimuli=pair.stimuli,
                    )
                )
        else:
            for q in block.questions:
                trials.append(Trial(id=q.id, block=block.id, kind="question", question=q))
        out.append(tuple(trials))
    return out


def _listed_trial(block: ForcedChoiceBlock, t: TrialSpec, *, practice: bool) -> Trial:
    return Trial(
        id=t.id,
        block=block.id,
        kind="forced_choice",
        practice=practice,
        levels=dict(t.levels),
        context=t.context,
        target=t.target,
    )


def _factorial_trials(
    spec: DefinitionSpec, block: ForcedChoiceBlock, path: tuple[Any, ...], report: Report
) -> list[Trial]:
    assert isinstance(block.trials, FactorialSpec)
    fs = block.trials
    unknown = [f for f in fs.factorial if f not in spec.factors]
    if unknown:
        report(path + ("factorial",), f"unknown factor(s) {', '.join(unknown)}")
        return []
    for key, templates in (("id", [fs.id]), ("context", fs.context), ("target", [fs.target])):
        extra = {f for t in templates for f in _template_fields(t)} - set(fs.factorial)
        if extra:
            report(
                path + (key,),
                f"template names {', '.join(sorted(extra))}, "
                "which is not a factor of this factorial",
            )
            return []
    return [
        Trial(
            id=_fill(fs.id, levels),
            block=block.id,
            kind="forced_choice",
            levels=levels,
            context=tuple(_fill(c, levels) for c in fs.context),
            target=_fill(fs.target, levels),
        )
        for levels in _factorial(spec, fs.factorial)
    ]


def _duplicates(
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


def _check(
    spec: DefinitionSpec,
    clips: Container[str],
    expanded: Sequence[tuple[Trial, ...]],
    report: Report,
) -> None:
    for path, message in _duplicates([b.id for b in spec.blocks], ("blocks",), "block id"):
        report(path, message)
    for i, q in enumerate(spec.demographics):
        for rel, message in q.problems():
            report(("demographics", i) + rel, message)
    for path, message in _duplicates(
        [q.id for q in spec.demographics], ("demographics",), "question id"
    ):
        report(path, message)
    block_ids = {b.id for b in spec.blocks}
    for i, lst in enumerate(spec.lists):
        for j, block_id in enumerate(lst.blocks):
            if block_id not in block_ids:
                report(("lists", i, "blocks", j), f"unknown block {block_id!r}")
    for path, message in _duplicates([lst.id for lst in spec.lists], ("lists",), "list id"):
        report(path, message)
    for i, rule in enumerate(spec.exclusions):
        needs_max = rule.rule in ("stalls_over", "onset_lag_over")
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
        if isinstance(block, QuestionnaireBlock):
            for q, question in enumerate(block.questions):
                for rel, message in question.problems():
                    report(path + ("questions", q) + rel, message)
            for p, message in _duplicates(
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
    for p, message in _duplicates([c.id for c in block.choices], path + ("choices",), "choice id"):
        report(p, message)
    for p, message in _duplicates(
        [c.key for c in block.choices], path + ("choices",), "key", field="key"
    ):
        report(p, message)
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
    for p, message in _duplicates([pair.id for pair in block.pairs], path + ("pairs",), "pair id"):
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
