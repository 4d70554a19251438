"""Mixed-effects models (lme4 through Rscript) and the response-time table per cell."""

from __future__ import annotations

from analysis import mixed
from analysis.report.inputs import Inputs
from analysis.report.writer import Writer

HEADING = "Mixed-effects models"
CAPTION = "Mixed-effects models: fixed effects, random-intercept SDs, likelihood-ratio tests"
METHOD = (
    "Generalised linear mixed models with crossed random intercepts for participants and "
    "items (stimuli), fitted with lme4 {lme4} in R {R} by maximum likelihood (Laplace "
    "approximation, bobyqa optimiser): `correct ~ audio * visual + (1 | participant) + "
    "(1 | item)` (binomial, logit link) on every answer, correct meaning the category the "
    "{intended} channel showed was chosen; the same formula for `dominance` (the answer is "
    "the voice's category) on the incongruent answers; and a linear mixed model of log "
    "response time (ms) of the correct answers, fitted by ML (REML = FALSE) so that its "
    "likelihood-ratio tests are valid. Factors are treatment-coded (first level of each as "
    "reference); estimates are on the logit (or log-ms) scale. Intervals are Wald 95 % "
    "(estimate +- 1.96 SE) and p the Wald z (normal reference also for the linear "
    "model's t). Each fixed term is tested by a likelihood-ratio chi-square test of type "
    "II: the interaction against the additive model, each main effect in the additive "
    "model. Rows `sd(participant)`, `sd(item)` give the random-intercept SDs. Columns "
    "`converged` and `singular` carry lme4's convergence check and its singular-fit test "
    "(a variance estimated at 0); a fit whose check warns is restarted once from its own "
    "estimates, its messages are printed below the table, and an LRT row's `converged` is "
    "that of its two fits. `models.R` with "
    "`models_data.csv` and `models_spec.csv` in the report folder reproduces every number: "
    "run `Rscript models.R` there."
)


def write(writer: Writer, inp: Inputs) -> None:
    """Write the response-time table, the model inputs and, where R runs, the model table."""
    fc, roles = inp.fc, inp.roles
    if fc.empty:
        return
    if not inp.support.both_channels or not inp.carriers:
        if not inp.extra.get("models"):
            return  # not asked for, and the design could not have them: nothing to say
        writer.left_out(
            HEADING,
            "mixed-effects models",
            "the models need an audio and a visual factor and a channel whose levels are "
            "the response categories",
        )
        return
    assert roles.audio is not None and roles.visual is not None
    intended_channel = "audio" if "audio" in inp.carriers else "visual"
    intended = inp.carriers[intended_channel]
    inp.say("mixed-effects models (lme4)")
    writer.text(
        "Response times",
        "Median and interquartile range (q1, q3: 25th and 75th percentiles) of the response "
        f"time per audio x visual cell, over the correct answers only (the {intended_channel} "
        "channel's category chosen).",
    )
    writer.table(
        "rt_cells",
        lambda: mixed.rt_table(fc, audio=roles.audio, visual=roles.visual, intended=intended),
        "Response time (ms) per cell, correct answers",
    )
    data = mixed.model_data(fc, audio=roles.audio, visual=roles.visual, intended=intended)
    spec = mixed.spec_of(data)
    if spec.empty:
        writer.text(HEADING)
        writer.skip(
            "table",
            "mixed_models",
            CAPTION,
            "no model has two participants, two items, a varying outcome and two levels of "
            "each factor yet",
        )
        return
    writer.written += mixed.write_inputs(writer.out_dir, data, spec)
    if not inp.extra.get("models"):
        # Fitting takes seconds for a pilot and minutes for a large study: asked for.
        reason = "not asked for (`avlab analyze --models` fits them with R and lme4)"
        writer.text(
            HEADING,
            f"Not fitted: {reason}. The model inputs and `models.R` are in the report folder: "
            "`Rscript models.R` there fits them by hand.",
        )
        return
    left = [m for m in mixed.FAMILIES if m not in set(spec["model"])]
    result = writer.compute("table", "mixed_models", CAPTION, lambda: mixed.fit(writer.out_dir))
    if isinstance(result, mixed.RNotFound):
        writer.text(
            HEADING,
            f"Not fitted: {result.reason}. Everything else in this report was computed. The "
            "model inputs are in the report folder: once R and lme4 are installed, "
            "`Rscript models.R` there fits them.",
        )
        writer.skip("table", "mixed_models", CAPTION, result.reason)
        return
    if result is None:
        writer.text(HEADING)
        return
    versions = result.attrs.get("versions", {})
    writer.text(
        HEADING,
        METHOD.format(
            lme4=versions.get("lme4", "?"), R=versions.get("R", "?"), intended=intended_channel
        ),
        *([f"Not fitted (too little data): {', '.join(left)}."] if left else []),
    )
    writer.table("mixed_models", result, CAPTION)
    for model, messages in result.attrs.get("messages", {}).items():
        if messages:
            writer.text(None, f"lme4 on `{model}`: " + "; ".join(messages) + ".")
