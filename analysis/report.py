"""Build the analysis folder of a study: tables/, figures/, report.html, metadata.json.

This is the only module of the package that writes files.

A partly completed study is analysed with the answers it has. Every valid export gets a
report, even one whose answers were all excluded: each table, test or figure that the data
present cannot support (too few participants, a single response label, no answers of a kind
yet, perfect separation ...) is replaced by "not computed: <reason>" where it would appear,
listed at the top of report.html, and recorded in metadata.json under ``not_computed``
(``kind`` table / test / figure / columns, ``name``, ``reason``; ``columns`` means a table was
written but some of its columns are empty, e.g. t intervals with one participant). The
statistics modules signal this by raising :class:`analysis.errors.InsufficientDataError`;
any other :class:`analysis.errors.AnalysisInputError` (a missing column, an unknown label, a
wrong factor role) still stops the analysis. A table that was not computed has no files,
except the three contract tables of DESIGN.md (confusion, confusion_by_context, preference):
they are always written, empty with their header when there is nothing to count. A warning
raised by a library while computing an item does not stop the report either: the result is
kept, marked "computed with a warning" on the page and listed under ``warnings`` in
metadata.json; deprecation and future warnings concern the code and are passed on.
"""

from __future__ import annotations

import datetime as dt
import html
import json
import platform
import re
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
import pandas as pd

from analysis import (
    agreement,
    channels,
    confusion,
    context,
    integration,
    plots,
    preference,
    recognition,
    survey,
)
from analysis.coding import levels_of
from analysis.definition import (
    choice_labels,
    exclusion_rules,
    factor_levels,
    pairwise_spec,
    questions,
)
from analysis.errors import AnalysisInputError, InsufficientDataError
from analysis.exclusions import apply_exclusions
from analysis.io import Study, read_export
from analysis.roles import ROLE_FLAGS, Roles, resolve_roles
from analysis.tables import to_html, to_latex, to_markdown

DEFAULT_SEED = 20261211
DEFAULT_PERMUTATIONS = 9999
DEFAULT_BOOTSTRAP = 9999
LIBRARIES = ("numpy", "pandas", "scipy", "statsmodels", "matplotlib", "ruamel.yaml")
T = TypeVar("T")
# Warnings about the code rather than the data: not recorded in the report, passed on.
PASSED_ON = (DeprecationWarning, PendingDeprecationWarning, FutureWarning)
# The three tables of DESIGN.md's output contract: always written, empty with this header
# when they cannot be computed (yet).
CONTRACT = {
    "confusion": list(confusion.CONFUSION_COLUMNS),
    "confusion_by_context": ["context", *confusion.CONFUSION_COLUMNS],
    "preference": ["pair", "condition", "count", "n", "percent"],
}
CONTRACT_CAPTIONS = {
    "confusion": "Confusion matrix (long form)",
    "confusion_by_context": "Confusion matrix per context (long form)",
    "preference": "Preference per pair and condition",
}
SECTIONS = ("context", "following", "recognition", "agreement", "models", "preference", "plots")


@dataclass
class _Writer:
    """Collects the files written, the HTML of each section and what was not computed."""

    out_dir: Path
    figures: bool = True
    written: list[Path] = field(default_factory=list)
    html_parts: list[str] = field(default_factory=list)
    not_computed: list[dict[str, str]] = field(default_factory=list)
    warned: list[dict[str, str]] = field(default_factory=list)

    def compute(self, kind: str, name: str, caption: str, fn: Callable[[], T]) -> T | None:
        """Run one computation; on too little data note why and return None.

        Warnings of the libraries (a degenerate fit, a test on constant values) do not
        stop the report: the result is kept and the warning is shown beside it and listed
        in metadata.json. Deprecation warnings are passed on, since they concern the code.
        """
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                result = fn()
            except InsufficientDataError as exc:
                self.skip(kind, name, caption, str(exc))
                result = None
        messages: list[str] = []
        for w in caught:
            if issubclass(w.category, PASSED_ON):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
                continue
            message = f"{w.category.__name__}: {str(w.message).splitlines()[0]}"
            # A warning on the way to "not computed" says nothing more about a result.
            if result is not None and message not in messages:
                messages.append(message)
        for message in messages:
            self.warned.append({"kind": kind, "name": name, "warning": message})
            self.html_parts.append(
                f'<p class="warning"><strong>{html.escape(caption)}</strong>: computed with a '
                f"warning ({html.escape(message)})</p>"
            )
        return result

    def skip(
        self,
        kind: str,
        name: str,
        caption: str,
        reason: str,
        *,
        header: list[str] | None = None,
    ) -> None:
        """Write "not computed: reason" in place of a table, test or figure.

        A table given a ``header`` is still written, empty, with those columns (the
        contract tables); any other table or figure that was not computed has no file.
        """
        self.not_computed.append({"kind": kind, "name": name, "reason": reason})
        self.html_parts.append(
            f'<p class="not-computed"><strong>{html.escape(caption)}</strong>: not computed: '
            f"{html.escape(reason)}</p>"
        )
        if header is not None:
            self.table(name, pd.DataFrame(columns=header), caption, show=False)

    def table(
        self,
        name: str,
        df: pd.DataFrame | Callable[[], pd.DataFrame] | None,
        caption: str,
        *,
        display: pd.DataFrame | None = None,
        show: bool = True,
    ) -> pd.DataFrame | None:
        """Write a table (computing it first when given a function); return it or None."""
        if callable(df):
            df = self.compute("table", name, caption, df)
        if df is None:
            return None
        tables = self.out_dir / "tables"
        tables.mkdir(parents=True, exist_ok=True)
        shown = df if display is None else display
        targets = {
            tables / f"{name}.csv": df.to_csv(index=False, lineterminator="\n"),
            tables / f"{name}.md": f"{caption}\n\n{to_markdown(shown)}",
            tables / f"{name}.tex": to_latex(shown, caption=caption, label=f"tab:{name}"),
        }
        for path, text in targets.items():
            path.write_text(text, encoding="utf-8")
            self.written.append(path)
        if show:
            links = " ".join(
                f'<a href="tables/{name}.{ext}">{ext}</a>' for ext in ("csv", "md", "tex")
            )
            self.html_parts.append(
                f'<div class="table">{to_html(shown, caption=caption)}'
                f'<p class="files">{links}</p></div>'
            )
        return df

    def figure(self, name: str, draw: Callable[[], Any], caption: str) -> None:
        """Draw a figure and write it as PNG and SVG (nothing when figures are off)."""
        if not self.figures:
            return
        fig = self.compute("figure", name, caption, draw)
        if fig is None:
            return
        figures = self.out_dir / "figures"
        figures.mkdir(parents=True, exist_ok=True)
        png, svg = figures / f"{name}.png", figures / f"{name}.svg"
        fig.savefig(png, dpi=150)
        fig.savefig(svg)
        self.written += [png, svg]
        inline = re.sub(r"^.*?(<svg)", r"\1", svg.read_text(encoding="utf-8"), flags=re.S)
        self.html_parts.append(
            f"<figure>{inline}<figcaption>{html.escape(caption)} "
            f'<a href="figures/{name}.png">png</a> <a href="figures/{name}.svg">svg</a>'
            "</figcaption></figure>"
        )

    @contextmanager
    def folded(self, summary: str) -> Iterator[None]:
        self.html_parts.append(f"<details><summary>{html.escape(summary)}</summary>")
        yield
        self.html_parts.append("</details>")

    def text(self, heading: str | None, *paragraphs: str) -> None:
        if heading:
            anchor = re.sub(r"[^a-z0-9]+", "-", heading.lower()).strip("-")
            self.html_parts.append(f'<h2 id="{anchor}">{html.escape(heading)}</h2>')
        self.html_parts += [f"<p>{html.escape(p)}</p>" for p in paragraphs]


def _drawn(size: tuple[float, float], plot: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    plot(*args, ax=fig.add_subplot(), **kwargs)
    return fig


def _rngs(seed: int) -> dict[str, np.random.Generator]:
    # One independent stream per section, so that a section's random numbers do not depend
    # on which other sections ran before it.
    children = np.random.SeedSequence(seed).spawn(len(SECTIONS))
    return {name: np.random.default_rng(s) for name, s in zip(SECTIONS, children, strict=True)}


def _neutral(levels: list[str]) -> str:
    return next((lv for lv in levels if lv.lower() == "neutral"), levels[0])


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
) -> list[Path]:
    """Compute every table and figure of a study and write them with report.html.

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

    Returns
    -------
    list of Path
        The files written, in order.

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
    say = progress or (lambda message: None)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    writer = _Writer(out_dir, figures=figures)
    rng = _rngs(seed)
    definition = study.definition
    # Roles are checked on every forced-choice answer, excluded or not: a wrong role is a
    # mistake in the input, not a matter of how many answers are left.
    _check_roles(study.answers.loc[study.answers["kind"] == "forced_choice"], roles)
    kept, excluded = apply_exclusions(study.answers, exclusion_rules(definition))
    fc = kept.loc[kept["kind"] == "forced_choice"]
    slug = str((definition or {}).get("slug") or study.answers["experiment"].iloc[0])
    writer.text(
        None,
        f"Study {slug}: {kept['participant'].nunique()} participants, "
        f"{len(kept)} answers analysed ({len(study.answers) - len(kept)} "
        "excluded). Seeds, resample counts and library versions are at the end.",
    )

    say("participants and exclusions")
    _sample_section(writer, study, kept, excluded)
    params = {"n_permutations": n_permutations, "n_bootstrap": n_bootstrap}
    if fc.empty:
        reason = _nothing_left("forced_choice", study, kept)
        writer.text("Identification", f"Not computed: {reason}.")
        for name in ("confusion", "confusion_by_context"):
            writer.skip("table", name, CONTRACT_CAPTIONS[name], reason, header=CONTRACT[name])
    else:
        levels = factor_levels(definition)
        audio_levels = levels.get(roles.audio) or levels_of(fc[roles.audio])
        visual_levels = levels.get(roles.visual) or levels_of(fc[roles.visual])
        labels = choice_labels(definition) or levels_of(fc["response"])
        if set(labels) == set(audio_levels):
            # Rows in the channels' level order, as in the paper's Table 1.
            labels = list(audio_levels)
        colors = plots.emotion_colors(list(dict.fromkeys([*labels, *audio_levels, *visual_levels])))
        shared = dict(
            fc=fc,
            roles=roles,
            labels=labels,
            audio_levels=audio_levels,
            visual_levels=visual_levels,
            colors=colors,
            rng=rng,
            say=say,
            **params,
        )
        say("confusion matrix")
        cm = _confusion_section(writer, **shared)
        if roles.context:
            _context_section(writer, levels=levels, **shared)
        else:
            writer.text(
                "Context bias",
                f"The study has no context factor (give {ROLE_FLAGS['context']} if it has one).",
            )
        _channel_section(writer, cm, audio_levels, visual_levels, colors)
        say("incongruent stimuli: sign-flip tests, bootstrap, GEE")
        _following_section(writer, cm, **shared)
        say("recognition of congruent stimuli")
        _recognition_section(writer, **shared)
        say("integration models")
        _model_section(writer, **shared)
    pw = kept.loc[kept["kind"] == "pairwise"]
    say("preference")
    _preference_section(writer, pw, definition, _nothing_left("pairwise", study, kept))
    q = kept.loc[kept["kind"] == "question"]
    if not q.empty:
        _questionnaire_section(writer, q, definition)
    run = {
        "seed": seed,
        **params,
        "roles": {"audio": roles.audio, "visual": roles.visual, "context": roles.context},
        "experiment": slug,
        "answers_in_export": len(study.answers),
        "answers_analysed": len(kept),
        "participants": int(kept["participant"].nunique()),
        "not_computed": writer.not_computed,
        "warnings": writer.warned,
        "generated_at": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "libraries": library_versions(),
    }
    meta_path = out_dir / "metadata.json"
    meta_path.write_text(json.dumps(run, indent=2) + "\n", encoding="utf-8")
    writer.written.append(meta_path)
    say("report.html")
    report_path = out_dir / "report.html"
    report_path.write_text(_page(slug, writer, run), encoding="utf-8")
    writer.written.insert(0, report_path)
    return writer.written


def _nothing_left(kind: str, study: Study, kept: pd.DataFrame) -> str:
    """Say why no answers of a kind are analysed: none given yet, or all excluded."""
    given = int((study.answers["kind"] == kind).sum())
    label = kind.replace("_", "-")
    if given == 0:
        return f"no {label} answers in the export yet"
    return f"all {given} {label} answers were excluded by the playback rules"


def _check_roles(fc: pd.DataFrame, roles: Roles) -> None:
    if fc.empty:
        return
    for role, column in (
        ("audio", roles.audio),
        ("visual", roles.visual),
        ("context", roles.context),
    ):
        if column is not None and column not in fc.columns:
            raise AnalysisInputError(
                f"the {role} factor {column!r} is not a column of answers.csv; give the right "
                f"name with {ROLE_FLAGS[role]}"
            )
        if column is not None and (fc[column].isna() | (fc[column].astype(str) == "")).any():
            raise AnalysisInputError(
                f"forced-choice answers with an empty {role} factor column {column!r}"
            )


def _sample_section(
    writer: _Writer, study: Study, kept: pd.DataFrame, excluded: pd.DataFrame
) -> None:
    writer.text(
        "Participants and exclusions",
        "The sample as a methods section reports it, counted over the participants "
        "whose answers are analysed.",
    )
    writer.table(
        "participants_summary",
        lambda: survey.participant_summary(study.participants, kept),
        "Participants",
    )
    notes = (
        "Answers are dropped when the export's excluded column names a rule; rules "
        "whose evidence column is absent from the export excluded nothing."
    )
    writer.text(None, notes)
    writer.table("exclusions", excluded, "Exclusions per rule")


def _confusion_section(
    writer: _Writer, *, fc, roles, labels, audio_levels, visual_levels, colors, **_: Any
) -> pd.DataFrame:
    cells = dict(
        audio=roles.audio,
        visual=roles.visual,
        labels=labels,
        audio_levels=audio_levels,
        visual_levels=visual_levels,
    )
    cm = confusion.confusion_table(fc, **cells)
    writer.text(
        "Confusion matrix",
        f"Responses per {roles.audio} (audio) x {roles.visual} (visual) stimulus, "
        "collapsed over the context: percent (count) of each column's n answers; "
        "bold cells are the congruent stimuli's correct answers "
        f"(chance {100 / len(labels):.0f} %). percent is unrounded in the CSV.",
    )
    writer.table("confusion", cm, CONTRACT_CAPTIONS["confusion"], show=False)
    writer.table(
        "confusion_table1",
        _wide_display(cm),
        "Confusion matrix: percent (count) per audio x visual column",
    )
    writer.figure(
        "confusion",
        lambda: _drawn((11, 4.8), plots.plot_confusion, cm, colors=colors),
        "Response distribution per audio-visual stimulus.",
    )
    if not roles.context:
        writer.skip(
            "table",
            "confusion_by_context",
            CONTRACT_CAPTIONS["confusion_by_context"],
            "the study has no context factor",
            header=CONTRACT["confusion_by_context"],
        )
        return cm
    by_ctx = confusion.confusion_table(fc, context=roles.context, **cells)
    writer.table(
        "confusion_by_context", by_ctx, CONTRACT_CAPTIONS["confusion_by_context"], show=False
    )
    with writer.folded("The confusion matrix per context level"):
        for level, part in by_ctx.groupby("context", sort=False, observed=True):
            writer.text(None, f"Context {level}:")
            writer.table(
                f"confusion_table1_{_slug(level)}",
                _wide_display(part.drop(columns="context")),
                f"Confusion matrix, context {level}",
            )
    return cm


def _slug(text: object) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "_", str(text)).strip("_").lower()


def _wide_display(cm: pd.DataFrame) -> pd.DataFrame:
    percent = confusion.confusion_wide(cm, value="percent")
    counts = confusion.confusion_wide(cm, value="count")
    rows = []
    for (a, r), pct_row in percent.iterrows():
        row = {"audio": a, "response": r}
        for v in percent.columns:
            p, k = pct_row[v], int(counts.loc[(a, r), v])
            cell = f"{p:.0f} ({k})" if pd.notna(p) else ""
            row[f"visual {v}"] = f"**{cell}**" if (a == v == r and cell) else cell
        rows.append(row)
        if r == percent.index.get_level_values(1)[-1]:
            totals = confusion.column_totals(cm).set_index(["audio", "visual"])["n"]
            rows.append(
                {
                    "audio": a,
                    "response": "n",
                    **{f"visual {v}": str(int(totals.loc[(a, v)])) for v in percent.columns},
                }
            )
    return pd.DataFrame(rows)


def _context_section(
    writer: _Writer, *, fc, roles, labels, levels, colors, rng, say, n_permutations, **_: Any
) -> None:
    ctx_levels = levels.get(roles.context) or levels_of(fc[roles.context])
    counts = context.context_counts(
        fc, context=roles.context, labels=labels, context_levels=ctx_levels
    )
    writer.text(
        "Context bias",
        f"Response totals per {roles.context} level. Every participant judges each "
        "audio-visual stimulus in every context, so the primary test shuffles the "
        "context labels within participant x stimulus (stratified permutation of G); "
        "the pooled chi-square, G and Monte Carlo p treat answers as independent and "
        "are descriptive. Adjusted residuals beyond +/-1.96 are marked "
        "(+/-2.87 is the Bonferroni bound over the cells). A nominal GEE of response on "
        "context is not reported: with about ten clusters and empty response cells it does "
        "not converge, and its Wald test is then not trustworthy.",
    )
    writer.table("context_counts", counts, "Responses per context, adjusted residuals")
    say(f"context bias: Monte Carlo and stratified permutation (B = {n_permutations})")
    perm = writer.compute(
        "test",
        "context_tests: stratified permutation G",
        "Stratified permutation test of context bias",
        lambda: context.stratified_permutation_g(
            fc,
            context=roles.context,
            strata=["participant", roles.audio, roles.visual],
            labels=labels,
            context_levels=ctx_levels,
            n_permutations=n_permutations,
            rng=rng["context"],
        ),
    )
    tests = writer.compute(
        "test",
        "context_tests: pooled chi-square, G, Monte Carlo",
        "Pooled tests of context bias (chi-square, G, Cramer's V, Monte Carlo)",
        lambda: context.context_tests(counts, n_resamples=n_permutations, rng=rng["context"]),
    )
    computed = [part for part in (perm, tests) if part is not None]
    if computed:
        writer.table(
            "context_tests", pd.concat(computed, ignore_index=True), "Tests of context bias"
        )
    say("context bias per stimulus (exploratory)")
    with writer.folded("Exploratory: context bias per audio-visual stimulus"):
        writer.text(
            None,
            "G per stimulus with context shuffled within participant, "
            "Benjamini-Hochberg FDR over stimuli; sparse tables: a screen only.",
        )
        writer.table(
            "context_by_stimulus",
            lambda: context.context_by_cell(
                fc,
                context=roles.context,
                audio=roles.audio,
                visual=roles.visual,
                labels=labels,
                context_levels=ctx_levels,
                n_permutations=min(n_permutations, 1999),
                rng=rng["context"],
            ),
            "Context bias per stimulus (exploratory)",
        )
    writer.figure(
        "context_bias",
        lambda: _drawn((8, 4.5), plots.plot_context_bias, counts, colors=colors),
        "Responses per context (the paper's Figure 4).",
    )


def _channel_section(
    writer: _Writer,
    cm: pd.DataFrame,
    audio_levels: list[str],
    visual_levels: list[str],
    colors: dict[str, str],
) -> None:
    writer.text(
        "Channel-specific recognition",
        "Stimuli with one channel neutral: the responses show what the other channel "
        "conveys alone (black edges: the response matching the varying channel).",
    )
    for fixed, level_list, name, title in (
        ("audio", audio_levels, "channel_neutral_voice", "Neutral voice, varying face"),
        ("visual", visual_levels, "channel_neutral_face", "Neutral face, varying voice"),
    ):
        neutral = _neutral(level_list)
        rec = confusion.channel_recognition(cm, fixed=fixed, level=neutral)
        writer.table(name, rec, f"{title} ({fixed} = {neutral})")
        writer.figure(
            name,
            lambda rec=rec, title=title: _drawn(
                (7, 4), plots.plot_channel_recognition, rec, title=title, colors=colors
            ),
            f"{title} (the paper's Figure {'5' if fixed == 'audio' else '6'}).",
        )


FOLLOWING_OUTPUTS = (
    ("table", "incongruent_following", "Channel following per incongruent pair"),
    ("table", "incongruent_following_participants", "Channel following per participant and pair"),
    ("table", "incongruent_gee", "GEE: logit P(answer follows the face), bias-reduced SE"),
    ("figure", "incongruent_following", "Channel following per incongruent pair"),
    ("figure", "incongruent_distributions", "Response distribution of every incongruent stimulus"),
)


def _following_section(
    writer: _Writer,
    cm: pd.DataFrame,
    *,
    fc,
    roles,
    colors,
    rng,
    n_permutations,
    n_bootstrap,
    **_: Any,
) -> None:
    writer.text(
        "Incongruent stimuli",
        "Share of answers that follow the face (pV), the voice (pA) or neither (pO). "
        "D = pV - pA is computed per participant and tested against 0 by an exact "
        "sign-flip permutation (the participant is the unit; Monte Carlo above 16 "
        "participants), Holm-corrected over the pairs; intervals are t (df = n - 1) "
        "and participant-bootstrap percentile. The GEE row estimates mean D from all "
        "answers, clustered by participant, with bias-reduced standard errors. This "
        "design has no unimodal baseline, so dominance is relative to how expressive "
        "each channel of this talking head is.",
    )
    inc = channels.incongruent_answers(fc, audio=roles.audio, visual=roles.visual)
    if inc.empty:
        for kind, name, caption in FOLLOWING_OUTPUTS:
            if kind == "table" or writer.figures:
                writer.skip(kind, name, caption, "no answers to incongruent stimuli yet")
        return
    by_p = channels.following_by_participant(inc, audio=roles.audio, visual=roles.visual)
    following = writer.table(
        "incongruent_following",
        lambda: channels.following_table(
            inc, by_p, n_resamples=n_permutations, n_bootstrap=n_bootstrap, rng=rng["following"]
        ),
        "Channel following per incongruent pair",
    )
    n_people = inc["participant"].nunique()
    if following is not None and n_people < 2:
        writer.skip(
            "columns",
            "incongruent_following: D_t_low/high, D_boot_low/high, GEE model row",
            "Intervals of D and the GEE row",
            "one participant so far: no between-participant variance",
        )
    gee_row = None if following is None else following.loc[following["row"] == "GEE model"]
    if n_people >= 2 and gee_row is not None and not gee_row.empty:
        method = str(gee_row["method"].iloc[0])
        if method.startswith("GEE not fitted: "):
            writer.skip(
                "columns",
                "incongruent_following: GEE model row",
                "The GEE row of the following table",
                method.removeprefix("GEE not fitted: "),
            )
    if following is not None and n_people <= 5:
        writer.text(
            None,
            f"With {n_people} participant(s) the exact sign-flip p cannot be below "
            f"2^(1-n) = {2.0 ** (1 - n_people):.3g}.",
        )
    writer.table(
        "incongruent_following_participants",
        by_p,
        "Channel following per participant and pair",
        show=False,
    )
    writer.table(
        "incongruent_gee",
        lambda: channels.following_gee(
            inc,
            participant="participant",
            audio=roles.audio,
            visual=roles.visual,
            context=roles.context,
        ),
        "GEE: logit P(answer follows the face), bias-reduced SE",
    )
    writer.figure(
        "incongruent_following",
        lambda: _drawn(
            (12, 4.5),
            plots.plot_following,
            channels.following_intervals(by_p),
            by_p,
            rng=rng["plots"],
        ),
        "Channel following per incongruent pair.",
    )
    present = set(zip(inc[roles.audio].astype(str), inc[roles.visual].astype(str), strict=True))
    pairs = [p for p in dict.fromkeys(zip(cm["audio"], cm["visual"], strict=True)) if p in present]
    writer.figure(
        "incongruent_distributions",
        lambda: _distribution_grid(cm, pairs, colors),
        "Response distribution of every incongruent stimulus (the paper's Figures "
        "7a and 7b are face sad / voice happy and face happy / voice sad).",
    )


def _distribution_grid(
    cm: pd.DataFrame, pairs: list[tuple[str, str]], colors: dict[str, str]
) -> Any:
    from matplotlib.figure import Figure

    ncols = 4
    nrows = -(-len(pairs) // ncols)
    fig = Figure(figsize=(3.2 * ncols, 2.6 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    for ax, (a, v) in zip(axes, pairs, strict=False):
        plots.plot_response_distribution(cm, audio=a, visual=v, colors=colors, ax=ax)
    for ax in axes[len(pairs) :]:
        ax.set_visible(False)
    return fig


RECOGNITION_OUTPUTS = (
    ("table", "recognition", "Recognition of congruent stimuli per emotion"),
    ("table", "recognition_participants", "Recognition per participant"),
    ("table", "agreement", "Overall accuracy and agreement (congruent stimuli)"),
    ("figure", "hu_vs_chance", "Unbiased hit rate against chance per emotion"),
)


def _recognition_section(
    writer: _Writer, *, fc, roles, labels, colors, rng, n_bootstrap, **_: Any
) -> None:
    writer.text(
        "Recognition of congruent stimuli",
        "Raw hit rate H and Wagner's (1993) unbiased hit rate Hu = hits^2 / (stimuli x "
        "uses), with its chance pc = (stimuli / N)(uses / N) per participant; Hu is "
        "tested against pc by a paired t-test on arcsine-square-root values across "
        "participants, Holm-corrected over emotions (Wilcoxon signed-rank p beside it, "
        "exact when there are no ties). "
        f"Chance for H is 1/{len(labels)}. d' one-vs-rest uses the log-linear "
        "correction.",
    )
    cong = recognition.congruent_answers(fc, audio=roles.audio, visual=roles.visual, labels=labels)
    if cong.empty:
        for kind, name, caption in RECOGNITION_OUTPUTS:
            if kind == "table" or writer.figures:
                writer.skip(kind, name, caption, "no answers to congruent stimuli yet")
    else:
        by_p = recognition.recognition_by_participant(
            fc, audio=roles.audio, visual=roles.visual, labels=labels
        )
        _, pooled = recognition.participant_matrices(
            cong.assign(_all="all"),
            participant="_all",
            stimulus=roles.audio,
            response="response",
            labels=labels,
        )
        table = writer.table(
            "recognition",
            lambda: recognition.recognition_table(by_p, pooled[0], labels),
            RECOGNITION_OUTPUTS[0][2],
        )
        if table is not None and table["p"].isna().all():
            writer.skip(
                "columns",
                "recognition: t, p, p_wilcoxon, p_holm",
                "Tests of Hu against chance",
                "one participant so far"
                if table["participants"].max() < 2
                else "Hu - pc does not vary between the participants",
            )
        writer.table("recognition_participants", by_p, RECOGNITION_OUTPUTS[1][2], show=False)
        writer.table(
            "agreement", lambda: recognition.agreement_table(pooled[0]), RECOGNITION_OUTPUTS[2][2]
        )
        writer.figure(
            "hu_vs_chance",
            lambda: _drawn((7, 4), plots.plot_hu, by_p, colors=colors),
            "Unbiased hit rate against chance per emotion.",
        )
    congruent = fc[roles.audio].astype(str) == fc[roles.visual].astype(str)
    writer.text(
        None,
        "Fleiss' kappa treats the listeners as raters of the trials "
        "(95 % percentile bootstrap over trials).",
    )
    writer.table(
        "fleiss_kappa",
        lambda: agreement.fleiss_table(
            fc,
            item="trial",
            labels=labels,
            n_bootstrap=n_bootstrap,
            rng=rng["agreement"],
            subsets={
                "congruent": congruent,
                "incongruent": ~congruent,
                "all": pd.Series(True, index=fc.index),
            },
        ),
        "Agreement between listeners (Fleiss' kappa)",
    )


def _model_section(
    writer: _Writer, *, fc, roles, labels, audio_levels, visual_levels, rng, **_: Any
) -> None:
    kwargs = dict(
        audio=roles.audio,
        visual=roles.visual,
        response="response",
        audio_levels=audio_levels,
        visual_levels=visual_levels,
        labels=labels,
    )
    counts = integration.cell_counts(fc, **kwargs)
    per_p = integration.cell_counts(fc, participant="participant", **kwargs)
    writer.text(
        "Integration models",
        "FLMP (relative goodness rule = main-effects multinomial logit, response ~ "
        "audio + visual), weighted averaging (WTAV) and the saturated model, fitted "
        "by maximum likelihood to the pooled counts. Likelihood-ratio tests treat "
        "answers as independent (descriptive); cv_loglik is the held-out "
        "log-likelihood over participant folds (higher is better). Without unimodal "
        "conditions channel values are identified only up to a per-response scale.",
    )
    models = writer.table(
        "integration_models",
        lambda: integration.model_table(counts, by_participant=per_p, rng=rng["models"]),
        "Integration models",
    )
    if models is not None and fc["participant"].nunique() < 2:
        writer.skip(
            "columns",
            "integration_models: cv_loglik",
            "Cross-validated log-likelihood",
            "one participant so far: no participant to hold out",
        )
    caption = "Likelihood-ratio tests between nested models"
    if models is None:
        writer.skip("table", "integration_tests", caption, "the models were not fitted")
    else:
        writer.table("integration_tests", lambda: integration.lr_tests(models), caption)


PREFERENCE_OUTPUTS = (
    ("table", "preference", "Preference per pair and condition"),
    ("table", "preference_position", "Choice of the first-shown clip"),
    ("table", "preference_order_model", "Order model of the preference"),
    ("table", "preference_listeners", "Listeners as the unit: preference across pairs"),
    ("figure", "preference", "Preference per pair"),
)


def _preference_section(
    writer: _Writer, pw: pd.DataFrame, definition: dict[str, Any] | None, why_empty: str
) -> None:
    spec = pairwise_spec(definition)
    if pw.empty:
        if spec is None:
            reason = "the study has no pairwise block"
        else:
            writer.text("Preference", f"Not computed: {why_empty}.")
            reason = why_empty
        writer.skip(
            "table", "preference", PREFERENCE_OUTPUTS[0][2], reason, header=CONTRACT["preference"]
        )
        if spec is not None:
            for kind, name, caption in PREFERENCE_OUTPUTS[1:]:
                if kind == "table" or writer.figures:
                    writer.skip(kind, name, caption, reason)
        return
    conditions = list(spec.conditions) if spec else sorted(pw["chosen_condition"].unique())
    pairs = [
        p for p in (spec.pairs if spec else sorted(pw["pair"].unique())) if p in set(pw["pair"])
    ]
    table = preference.preference_table(pw, conditions=conditions, pairs=pairs)
    position = preference.position_table(pw)
    first = position.set_index("pair")
    table["first_position_percent"] = table["pair"].map(first["percent"])
    table["p_first_position"] = table["pair"].map(first["p"])
    writer.text(
        "Preference",
        f"Choices per pair: {' vs '.join(conditions)}. Each pair's choices come from "
        "different participants, so the exact binomial test against .5 is valid per "
        "pair (Holm over pairs); the Wilson interval is reported (Clopper-Pearson "
        "beside it). The first-position rate is how often the clip shown first was "
        "chosen; with n = 10 only 0-1 or 9-10 of 10 can reach p < .05.",
    )
    writer.table("preference", table, PREFERENCE_OUTPUTS[0][2])
    writer.table("preference_position", position, PREFERENCE_OUTPUTS[1][2])
    target = conditions[0]
    if len(conditions) == 2 and {"first", "chosen"} <= set(pw.columns):
        writer.table(
            "preference_order_model",
            lambda: preference.order_model(pw, target=target),
            f"logit P({target}) = b0 + b1 x order (order +.5: {target} shown first)",
        )
    writer.table(
        "preference_listeners",
        lambda: preference.listener_preference(pw, target=target),
        f"Listeners as the unit: share of pairs where {target} was chosen, sign test",
    )
    writer.figure(
        "preference",
        lambda: _drawn((7, 3), plots.plot_preference, table, condition=target),
        f"Preference for the {target} clip (Table 2).",
    )


def _questionnaire_section(
    writer: _Writer, q: pd.DataFrame, definition: dict[str, Any] | None
) -> None:
    asked = questions(definition)
    writer.text("Exit questionnaire", "Answers to the closed questions, and the comments.")
    writer.table(
        "questionnaire",
        lambda: survey.questionnaire_counts(q, questions=asked),
        "Exit questions",
    )
    writer.table("comments", lambda: survey.comments(q, questions=asked), "Comments")


CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em}h2{margin-top:2em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:.5em 0;font-size:.85em}
caption{text-align:left;font-weight:600;padding:.3em 0}
th,td{border-bottom:1px solid #ddd;padding:.2em .5em;text-align:left;white-space:nowrap}
.table{overflow-x:auto;max-width:100%}
details{margin:.8em 0}summary{cursor:pointer;font-weight:600}
td.num,th.num{text-align:right;font-variant-numeric:tabular-nums}
figure{margin:1em 0}figure svg{max-width:100%;height:auto}
figcaption,.files{font-size:.8em;color:#555}
nav a{margin-right:1em}.meta{font-size:.8em;color:#555}
.not-computed,.warning,.not-computed-summary{color:#8a4b00}
"""


def _page(slug: str, writer: _Writer, run: dict[str, Any]) -> str:
    parts = writer.html_parts
    headings = re.findall(r'<h2 id="([^"]+)">([^<]+)</h2>', "".join(parts))
    nav = " ".join(f'<a href="#{anchor}">{title}</a>' for anchor, title in headings)
    meta = html.escape(json.dumps(run, indent=1))
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>avlab analysis: {html.escape(slug)}</title><style>{CSS}</style></head><body>"
        f"<h1>Analysis of {html.escape(slug)}</h1><nav>{nav}</nav>"
        + _summary(writer)
        + "\n".join(parts)
        + f'<h2 id="metadata">Reproducibility</h2><pre class="meta">{meta}</pre>'
        "</body></html>\n"
    )


def _summary(writer: _Writer) -> str:
    """List, at the top of the page, what was not computed and what warned."""
    items = [
        f"<li>{html.escape(entry['kind'])} {html.escape(entry['name'])}: not computed: "
        f"{html.escape(entry['reason'])}</li>"
        for entry in writer.not_computed
    ] + [
        f"<li>{html.escape(entry['kind'])} {html.escape(entry['name'])}: computed with a "
        f"warning ({html.escape(entry['warning'])})</li>"
        for entry in writer.warned
    ]
    if not items:
        return '<p class="complete">Every table, test and figure was computed.</p>'
    return (
        '<div class="not-computed-summary"><p>With the answers so far, '
        f"{len(writer.not_computed)} item(s) could not be computed and {len(writer.warned)} "
        "warned; each is also noted where it would appear.</p><ul>" + "".join(items) + "</ul></div>"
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
    return build(
        study,
        Path(out_dir),
        roles=roles,
        seed=seed,
        n_permutations=n_permutations,
        n_bootstrap=n_bootstrap,
        progress=progress,
        figures=figures,
    )
