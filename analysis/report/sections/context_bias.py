"""Context bias: does the response distribution depend on the context (the paper's Figure 4)?"""

from __future__ import annotations

import pandas as pd

from analysis import context, plots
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
    writer.figure(
        "context_bias",
        lambda: drawn((8, 4.5), plots.plot_context_bias, counts),
        "Figure 4: responses per emotion in each context, bars in the definition's order "
        "of the contexts (+/-: adjusted residual beyond 1.96).",
    )
