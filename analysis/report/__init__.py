"""Build the analysis folder of a study: tables/, figures/, report.html, metadata.json.

The package is the only part of the analysis that writes files: :mod:`.writer` (tables in
CSV, Markdown and LaTeX, figures in PNG and SVG), :mod:`.page` (the HTML shell), and
:mod:`.sections` (one module per topic, in report order). Public entry points:
:func:`analyze_export` (an export folder in, a report folder out) and :func:`build` (a
:class:`~analysis.io.Study` in).

A partly completed study is analysed with the answers it has. Every valid export gets a
report, even one whose answers were all excluded: each table, test or figure that the data
present cannot support (too few participants, a single response label, no answers of a kind
yet, perfect separation ...) is replaced by "not computed: <reason>" where it would appear,
listed at the top of report.html, and recorded in metadata.json under ``not_computed``
(``kind`` table / test / figure / columns, ``name``, ``reason``; ``columns`` means a table was
written but some of its columns are empty, e.g. t intervals with one participant). What the
*design* cannot support (channel dominance when the voice carries no emotion, a context test
without a context factor ...) is left out with its reason, on the page and in metadata.json
under ``left_out`` (``topic``, ``reason``). The statistics modules signal too few answers by
raising :class:`analysis.errors.InsufficientDataError`; any other
:class:`analysis.errors.AnalysisInputError` (a missing column, an unknown label, a wrong
factor role) still stops the analysis. A table that was not computed has no files, except the
three contract tables of DESIGN.md (confusion, confusion_by_context, preference): they are
always written, empty with their header when there is nothing to count. A warning raised by a
library while computing an item does not stop the report either: the result is kept, marked
"computed with a warning" on the page and listed under ``warnings`` in metadata.json;
deprecation and future warnings concern the code and are passed on.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import platform
from collections.abc import Callable
from importlib import metadata as importlib_metadata
from pathlib import Path

import pandas as pd

from analysis import plots
from analysis.catch import catch_table, is_catch
from analysis.coding import levels_of
from analysis.definition import choice_labels, exclusion_rules, factor_levels, factor_roles
from analysis.errors import AnalysisInputError
from analysis.exclusions import apply_exclusions, judge_answers
from analysis.io import ANALYSED_KINDS, ROLE_SCORED_KINDS, TIMESTAMP_COLUMNS, Study, read_export
from analysis.modes import modes_of, shown
from analysis.report.contract import CONTRACT, CONTRACT_CAPTIONS
from analysis.report.inputs import Inputs, streams
from analysis.report.page import page
from analysis.report.sections import KIND_SECTIONS, SECTIONS
from analysis.report.writer import Writer
from analysis.roles import CHANNELS, ROLE_FLAGS, Roles, resolve_roles
from analysis.support import design_support
from avlab_core.kinds import KINDS

DEFAULT_SEED = 20261211
DEFAULT_PERMUTATIONS = 9999
DEFAULT_BOOTSTRAP = 9999
LIBRARIES = ("numpy", "pandas", "scipy", "statsmodels", "matplotlib", "ruamel.yaml")
# The old private name of the writer, kept for callers that reach it (tests, the console).
_Writer = Writer

__all__ = [
    "CONTRACT",
    "CONTRACT_CAPTIONS",
    "DEFAULT_BOOTSTRAP",
    "DEFAULT_PERMUTATIONS",
    "DEFAULT_SEED",
    "SECTIONS",
    "Writer",
    "analyze_export",
    "build",
    "library_versions",
    "prepare",
]


def library_versions() -> dict[str, str]:
    """Return the versions of Python and the libraries the analysis depends on.

    Returns
    -------
    dict of str to str
    """
    versions = {"python": platform.python_version()}
    for name in LIBRARIES:
        try:
            versions[name] = importlib_metadata.version(name)
        except importlib_metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def prepare(
    study: Study,
    *,
    roles: Roles,
    seed: int = DEFAULT_SEED,
    n_permutations: int = DEFAULT_PERMUTATIONS,
    n_bootstrap: int = DEFAULT_BOOTSTRAP,
    progress: Callable[[str], None] | None = None,
) -> Inputs:
    """Apply the exclusions and decide labels, levels, colours and what the design supports.

    Parameters
    ----------
    study : Study
    roles : Roles
    seed, n_permutations, n_bootstrap : int
    progress : callable, optional

    Returns
    -------
    Inputs
        What every section reads (also what ``avlab compare`` reads per export).

    Raises
    ------
    AnalysisInputError
        When a role names a column the answers lack or holds empty values.
    """
    definition = study.definition
    # Roles are checked on every identification answer, excluded or not: a wrong role is a
    # mistake in the input, not a matter of how many answers are left.
    # Catch trials are checks of attention, not the design: they set no factor levels, so
    # they are left out of the roles' check, the modes and every table but their own.
    design = ~is_catch(study.answers)
    every_fc = study.answers.loc[study.answers["kind"].isin(ROLE_SCORED_KINDS) & design]
    _check_roles(every_fc, roles)
    # Judged with the catch rows, which the catch rules read; counted without them.
    judged = judge_answers(study.answers, definition, study.participants)
    catch = is_catch(judged)
    # The timestamps are read by the screening only (analysis.io): left out of the answers
    # kept and of every frame taken from them (30 MB for a million answers).
    read = [c for c in judged.columns if c not in TIMESTAMP_COLUMNS]
    kept, excluded = apply_exclusions(
        judged, exclusion_rules(definition), rows=~catch, columns=read
    )
    fc = kept.loc[kept["kind"].isin(ROLE_SCORED_KINDS)]
    declared = factor_levels(definition)
    levels = {f: declared.get(f) or levels_of(fc[f]) for f in roles.factors if f in study.answers}
    channel_levels = [lv for c, f in roles.channels.items() for lv in levels.get(f, [])]
    labels = choice_labels(definition) or levels_of(fc["response"])
    for factor in roles.channels.values():
        if set(labels) == set(levels.get(factor, [])):
            # Rows in the channel's level order, as in the paper's Table 1.
            labels = list(levels[factor])
            break
    colors = plots.emotion_colors(list(dict.fromkeys([*labels, *channel_levels])))
    # The modes are the design's: read from every identification answer, excluded or not.
    modes = modes_of(every_fc, audio=roles.audio, visual=roles.visual)
    support = design_support(
        roles,
        labels=labels,
        levels=levels,
        modes=modes,
        incongruent=_incongruent(every_fc, roles),
    )
    extra: dict[str, object] = {
        f"role_{name}": role for name, role in factor_roles(definition).items() if role
    }
    return Inputs(
        study=study,
        kept=kept,
        excluded=excluded,
        roles=roles,
        support=support,
        labels=labels,
        levels=levels,
        colors=colors,
        rng=streams(seed),
        say=progress or (lambda message: None),
        n_permutations=n_permutations,
        n_bootstrap=n_bootstrap,
        extra=extra,
        catch=catch_table(judged.loc[catch], judged.loc[~catch]),
    )


def build(
    study: Study,
    out_dir: Path,
    *,
    roles: Roles,
    seed: int = DEFAULT_SEED,
    n_permutations: int = DEFAULT_PERMUTATIONS,
    n_bootstrap: int = DEFAULT_BOOTSTRAP,
    progress: Callable[[str], None] | None = None,
    figures: bool = True,
    models: bool = False,
) -> list[Path]:
    """Compute every table and figure the design supports and write them with report.html.

    Parameters
    ----------
    study : Study
        From :func:`analysis.io.read_export`.
    out_dir : Path
        Output folder (created; files of the same name are replaced).
    roles : Roles
        Which factor is the audio channel, the visual channel and the context.
    seed : int
        Seed of every permutation, Monte Carlo and bootstrap draw (written to metadata).
    n_permutations : int
        Permutations, Monte Carlo tables and sign flips.
    n_bootstrap : int
        Bootstrap resamples.
    progress : callable, optional
        Called with a short message before each long step.
    figures : bool
        Draw the figures (False writes only tables, report and metadata: for quick checks).
    models : bool
        Fit the mixed-effects models with R and lme4 (``--models``): minutes for a large
        study, so asked for; their inputs and ``models.R`` are written either way.

    Returns
    -------
    list of Path
        The files written, report.html first.

    Raises
    ------
    AnalysisInputError
        When a role names a column the answers lack or holds empty values. Too few
        answers for a table, test or figure is not an error: it is replaced by a
        "not computed: <reason>" note in report.html and listed under ``not_computed`` in
        metadata.json (the contract tables are still written, empty, with their header).
    """
    import matplotlib

    matplotlib.use("Agg")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    writer = Writer(out_dir, figures=figures)
    inp = prepare(
        study,
        roles=roles,
        seed=seed,
        n_permutations=n_permutations,
        n_bootstrap=n_bootstrap,
        progress=progress,
    )
    inp.extra["models"] = models
    kept = inp.kept
    # A count, not a frame: a copy of the analysed rows lived as long as the report (66 MB).
    n_analysed = int(kept["kind"].isin(ANALYSED_KINDS).sum())
    slug = study.definition.slug if study.definition else str(study.answers["experiment"].iloc[0])
    writer.text(
        None,
        f"Study {slug}: {kept['participant'].nunique()} participants, "
        f"{n_analysed} answers analysed ({len(study.answers) - len(kept)} "
        "excluded). Seeds, resample counts and library versions are at the end.",
    )
    used = set(kept["kind"]) | set(study.definition.item_kinds if study.definition else ())
    for kind, section in KIND_SECTIONS:
        if kind is None or kind in used:
            section.write(writer, inp)
        elif KINDS[kind].always_reported and kind not in writer.kinds_left_out:
            # A kind the study has no block of: one line for all its sections, not a flag.
            writer.kinds_left_out.add(kind)
            writer.left_out(
                KINDS[kind].title,
                KINDS[kind].title.lower(),
                f"the study has no {KINDS[kind].block_kind} block",
            )
    for name, header in CONTRACT.items():
        # The contract's tables exist in every analysis, empty when the design has none.
        if not (out_dir / "tables" / f"{name}.csv").exists():
            writer.table(name, pd.DataFrame(columns=header), CONTRACT_CAPTIONS[name], show=False)
    run = {
        "seed": seed,
        "n_permutations": n_permutations,
        "n_bootstrap": n_bootstrap,
        "roles": {
            "audio": roles.audio,
            "visual": roles.visual,
            "context": roles.context,
            "others": list(roles.others),
        },
        "carriers": list(inp.support.carriers),
        "presentation_modes": list(inp.support.modes),
        "experiment": slug,
        "answers_in_export": len(study.answers),
        "answers_analysed": n_analysed,
        "participants": int(kept["participant"].nunique()),
        "reading_notes": list(study.notes),
        "left_out": writer.design_left_out,
        "not_computed": writer.not_computed,
        "warnings": writer.warned,
        "generated_at": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "libraries": library_versions(),
    }
    meta_path = out_dir / "metadata.json"
    meta_path.write_text(json.dumps(run, indent=2) + "\n", encoding="utf-8")
    writer.written.append(meta_path)
    inp.say("report.html")
    report_path = out_dir / "report.html"
    report_path.write_text(page(slug, writer, run), encoding="utf-8")
    writer.written.insert(0, report_path)
    return writer.written


def _incongruent(fc: pd.DataFrame, roles: Roles) -> bool:
    """Return True when an answer showed both channels at different levels."""
    if roles.audio is None or roles.visual is None or fc.empty:
        return False
    a, v = fc[roles.audio], fc[roles.visual]
    both = shown(a) & shown(v)
    return bool((a[both].astype(str) != v[both].astype(str)).any())


def _check_roles(fc: pd.DataFrame, roles: Roles) -> None:
    if fc.empty:
        return
    named = {"audio": roles.audio, "visual": roles.visual, "context": roles.context}
    for role, column in named.items():
        if column is not None and column not in fc.columns:
            raise AnalysisInputError(
                f"the {role} factor {column!r} is not a column of answers.csv; give the right "
                f"name with {ROLE_FLAGS[role]}"
            )
    both = roles.audio is not None and roles.visual is not None
    for role, column in named.items():
        if column is None:
            continue
        empty = ~shown(fc[column])
        if both and role in CHANNELS:
            # An empty channel means the trial did not show it (a voice-only or face-only
            # block): only a trial that shows neither channel is a mistake.
            other = roles.visual if role == "audio" else roles.audio
            empty &= ~shown(fc[other])
        if empty.any():
            neither = " and none in the other channel" if both and role in CHANNELS else ""
            raise AnalysisInputError(
                f"forced-choice answers with an empty {role} factor column {column!r}{neither}"
            )


def analyze_export(
    export_dir: Path,
    out_dir: Path,
    *,
    audio_factor: str | None = None,
    visual_factor: str | None = None,
    context_factor: str | None = None,
    seed: int = DEFAULT_SEED,
    n_permutations: int = DEFAULT_PERMUTATIONS,
    n_bootstrap: int = DEFAULT_BOOTSTRAP,
    progress: Callable[[str], None] | None = None,
    figures: bool = True,
    models: bool = False,
) -> list[Path]:
    """Read an export folder, resolve the factor roles and build the whole analysis.

    Parameters
    ----------
    export_dir : Path
        The export folder (answers.csv, participants.csv, experiment.yaml).
    out_dir : Path
        Output folder.
    audio_factor, visual_factor, context_factor : str, optional
        Override or supply the factor roles (``--audio-factor`` ...).
    seed : int
    n_permutations, n_bootstrap : int
    progress : callable, optional
    figures : bool
    models : bool
        Fit the mixed-effects models (R and lme4), see :func:`build`.

    Returns
    -------
    list of Path
        The files written, report.html first.

    Examples
    --------
    >>> analyze_export(Path("tests/data/export_tutor"), Path("out"))  # doctest: +SKIP
    """
    study = read_export(Path(export_dir))
    roles = resolve_roles(
        study.definition, audio=audio_factor, visual=visual_factor, context=context_factor
    )
    if roles.inferred:
        study = dataclasses.replace(study, notes=(*study.notes, roles.inferred))
    return build(
        study,
        Path(out_dir),
        roles=roles,
        seed=seed,
        n_permutations=n_permutations,
        n_bootstrap=n_bootstrap,
        progress=progress,
        figures=figures,
        models=models,
    )
