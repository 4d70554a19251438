"""Integration models of the two channels: FLMP, weighted averaging, saturated."""

from __future__ import annotations

from analysis import integration
from analysis.report.inputs import Inputs
from analysis.report.writer import Writer

HEADING = "Integration models"


def write(writer: Writer, inp: Inputs) -> None:
    """Write the model table (fit, AIC, BIC, RMSD, cross-validated log-likelihood) and LR tests."""
    fc, roles = inp.fc, inp.roles
    if fc.empty:
        return
    if not inp.support.supports("integration"):
        writer.left_out(HEADING, "integration models", inp.support.left_out["integration"])
        return
    inp.say("integration models")
    kwargs = dict(
        audio=roles.audio,
        visual=roles.visual,
        response="response",
        audio_levels=inp.channel_levels("audio"),
        visual_levels=inp.channel_levels("visual"),
        labels=inp.labels,
    )
    counts = integration.cell_counts(fc, **kwargs)
    per_p = integration.cell_counts(fc, participant="participant", **kwargs)
    writer.text(
        HEADING,
        "FLMP (relative goodness rule = main-effects multinomial logit, response ~ "
        "audio + visual), weighted averaging (WTAV) and the saturated model, fitted "
        "by maximum likelihood to the pooled counts. Likelihood-ratio tests treat "
        "answers as independent (descriptive); cv_loglik is the held-out "
        "log-likelihood over participant folds (higher is better). Without unimodal "
        "conditions channel values are identified only up to a per-response scale.",
    )
    models = writer.table(
        "integration_models",
        lambda: integration.model_table(counts, by_participant=per_p, rng=inp.rng["models"]),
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
