"""Context bias: does the response distribution depend on the context (the paper's Figure 4)?"""

from __future__ import annotations

import pandas as pd

from analysis import context, plots
from analysis.definition import context_emotions
from analysis.report.inputs import Inputs
from analysis.report.writer import Writer, drawn

HEADING = "Context bias"


def write(writer: Writer, inp: Inputs) -> None:
    """Write the context x response counts, the permutation and pooled tests, Figure 4."""
    fc, roles = inp.fc, inp.roles
    if fc.empty:
        return
    if not inp.support.supports("context"):
        writer.left_out(HEADING, "context bias", inp.support.left_out["context"])
        return
    ctx_levels = inp.levels.get(roles.context or "")
    stimulus = [inp.column("audio"), inp.column("visual"), *roles.others]
    counts = context.context_counts(
        fc, context=roles.context, labels=inp.labels, context_levels=ctx_levels
    )
    writer.text(
        HEADING,
        f"Response totals per {roles.context} level. Every participant judges each "
        "stimulus in every context, so the primary test shuffles the "
        "context labels within participant x stimulus (stratified permutation of G); "
        "the pooled chi-square, G and Monte Carlo p treat answers as independent and "
        "are descriptive. Adjusted residuals beyond +/-1.96 are marked "
        "(+/-2.87 is the Bonferroni bound over the cells). A nominal GEE of response on "
        "context is not reported: with about ten clusters and empty response cells it does "
        "not converge, and its Wald test is then not trustworthy.",
    )
    writer.table("context_counts", counts, "Responses per context, adjusted residuals")
    inp.say(f"context bias: Monte Carlo and stratified permutation (B = {inp.n_permutations})")
    perm = writer.compute(
        "test",
        "context_tests: stratified permutation G",
        "Stratified permutation test of context bias",
        lambda: context.stratified_permutation_g(
            fc,
            context=roles.context,
            strata=["participant", *[s for s in stimulus if fc[s].nunique() > 1]],
            labels=inp.labels,
            context_levels=ctx_levels,
            n_permutations=inp.n_permutations,
            rng=inp.rng["context"],
        ),
    )
    tests = writer.compute(
        "test",
        "context_tests: pooled chi-square, G, Monte Carlo",
        "Pooled tests of context bias (chi-square, G, Cramer's V, Monte Carlo)",
        lambda: context.context_tests(
            counts, n_resamples=inp.n_permutations, rng=inp.rng["context"]
        ),
    )
    computed = [part for part in (perm, tests) if part is not None]
    if computed:
        writer.table(
            "context_tests", pd.concat(computed, ignore_index=True), "Tests of context bias"
        )
    inp.say("context bias per stimulus (exploratory)")
    with writer.folded("Exploratory: context bias per stimulus"):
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
                audio=inp.column("audio"),
                visual=inp.column("visual"),
                labels=inp.labels,
                context_levels=ctx_levels,
                n_permutations=min(inp.n_permutations, 1999),
                rng=inp.rng["context"],
            ),
            "Context bias per stimulus (exploratory)",
        )
    _figures(writer, inp, counts)


def _figures(writer: Writer, inp: Inputs, counts: pd.DataFrame) -> None:
    """Write Figure 4 as the paper draws it, and every response (neutral too) beside it."""
    factor = inp.roles.context or "context"
    ties = context_emotions(
        inp.study.definition,
        context=factor,
        channels=list(inp.roles.channels.values()),
        labels=inp.labels,
    )
    contexts = list(dict.fromkeys(counts["context"].astype(str)))
    names = {
        level: f"{i} {level}" + (f" ({ties[level]})" if level in ties else "")
        for i, level in enumerate(contexts, start=1)
    }
    shown = context.figure4_responses(inp.labels, ties)
    why = (
        "the emotions the contexts call for, in the contexts' order"
        if ties
        else "every response but the neutral one"
    )
    for name, responses, caption in (
        (
            "context_bias",
            shown,
            f"Figure 4: total number of responses for each emotion in each {factor} "
            f"({why}, as the paper draws it; +/-: adjusted residual beyond 1.96).",
        ),
        (
            "context_bias_all_responses",
            list(inp.labels),
            f"Every response per {factor}, neutral included (not one of the paper's figures).",
        ),
    ):
        if name == "context_bias_all_responses" and responses == shown:
            continue
        writer.figure(
            name,
            lambda responses=responses: drawn(
                (8, 4.5),
                plots.plot_context_bias,
                counts,
                responses=responses,
                context_names=names,
                legend_title=factor,
            ),
            caption,
        )
