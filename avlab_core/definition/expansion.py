"""Expansion of templates: ``{factor}`` in media entries (``for_each``) and factorial trials.

The full factorial of the named factors is built in the order the factors and their levels are
declared."""

from __future__ import annotations

import itertools
import re
import string
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from avlab_core import hearing
from avlab_core.definition.errors import Report
from avlab_core.definition.model import Clip, Trial
from avlab_core.definition.schema import (
    ID_PATTERN,
    DefinitionSpec,
    FactorialSpec,
    ForcedChoiceBlock,
    HeadphoneCheckBlock,
    PairwiseBlock,
    TrialSpec,
)


def template_fields(template: str) -> list[str]:
    return [name for _, name, _, _ in string.Formatter().parse(template) if name is not None]


def template_pattern(template: str) -> re.Pattern[str]:
    """Return a regex matching every string the template can produce."""
    parts = string.Formatter().parse(template)
    return re.compile(
        "".join(re.escape(text) + (".+" if name is not None else "") for text, name, _, _ in parts)
    )


def _fill(template: str, levels: Mapping[str, str]) -> str:
    return template.format_map(dict(levels))


def factorial(spec: DefinitionSpec, names: Sequence[str]) -> Iterator[dict[str, str]]:
    for combo in itertools.product(*(spec.factors[n].levels for n in names)):
        yield dict(zip(names, combo, strict=True))


@dataclass(frozen=True)
class ClipIndex:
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


def expand_media(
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
            unresolved.append(template_pattern(clip_id))
            continue
        speak = clip.speak
        templated = [clip_id, clip.video or "", clip.audio or "", clip.track or ""]
        templated += [speak.text, speak.emotion] if speak else []
        missing = {f for t in templated for f in template_fields(t)} - set(clip.for_each)
        if missing:
            report(path, f"template names {', '.join(sorted(missing))}, not listed in for_each")
            unresolved.append(template_pattern(clip_id))
            continue
        for levels in factorial(spec, clip.for_each) if clip.for_each else [{}]:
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
                speak=speak.model_copy(
                    update={
                        "text": _fill(speak.text, levels),
                        "emotion": _fill(speak.emotion, levels),
                    }
                )
                if speak
                else None,
            )
    for block in spec.blocks:
        if isinstance(block, HeadphoneCheckBlock):
            clips.update(headphone_clips(block))
    return clips, unresolved


def headphone_clip_id(block: HeadphoneCheckBlock, trial_id: str) -> str:
    """Return the id of the generated clip a hearing-check trial plays."""
    return f"{block.id}.{trial_id}"


def headphone_trials(block: HeadphoneCheckBlock) -> list[Trial]:
    """Return a hearing check's trials: calibration, then every attempt's screening trials.

    All attempts are in the plan from the start; the ones a participant does not need are
    dropped from the stored plan when an attempt passes (``app.services.hearing``).
    """
    trials = []
    if block.calibration:
        trials.append(
            Trial(
                id="calibration",
                block=block.id,
                kind="headphone_check",
                target=headphone_clip_id(block, "calibration"),
            )
        )
    for attempt in range(1, block.attempts + 1):
        for test in block.tests:
            for i in range(1, block.trials + 1):
                trial_id = f"a{attempt}-{test}-{i}"
                seed = hearing.trial_seed(block.seed, attempt, test, i)
                trials.append(
                    Trial(
                        id=trial_id,
                        block=block.id,
                        kind="headphone_check",
                        target=headphone_clip_id(block, trial_id),
                        expected=str(hearing.answer_of(seed)),
                        attempt=attempt,
                        levels={"test": test},
                    )
                )
    return trials


def headphone_clips(block: HeadphoneCheckBlock) -> dict[str, Clip]:
    """Return the generated clips of a hearing check, by clip id."""
    clips = {}
    for trial in headphone_trials(block):
        assert trial.target is not None
        if trial.attempt is None:
            spec = ("calibration", block.seed)
        else:
            test = trial.levels["test"]
            number = int(trial.id.rsplit("-", 1)[1])
            spec = (test, hearing.trial_seed(block.seed, trial.attempt, test, number))
        clips[trial.target] = Clip(id=trial.target, generated=spec)
    return clips


def expand_trials(spec: DefinitionSpec, report: Report) -> list[tuple[Trial, ...]]:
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
        elif isinstance(block, HeadphoneCheckBlock):
            trials.extend(headphone_trials(block))
        else:
            for q in block.questions:
                trials.append(Trial(id=q.id, block=block.id, kind="question", question=q))
        out.append(tuple(trials))
    return out


def _listed_trial(block: ForcedChoiceBlock, t: TrialSpec, *, practice: bool) -> Trial:
    expected = t.catch
    if expected is None and practice and block.feedback:
        expected = t.levels.get(block.feedback)
    return Trial(
        id=t.id,
        block=block.id,
        kind="forced_choice",
        practice=practice,
        levels=dict(t.levels),
        context=t.context,
        target=t.target,
        expected=expected,
        catch=t.catch is not None,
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
        extra = {f for t in templates for f in template_fields(t)} - set(fs.factorial)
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
        for levels in factorial(spec, fs.factorial)
    ]
