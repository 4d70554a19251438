"""Incongruent stimuli: do answers follow the face, the voice or neither (Figures 7a, 7b)?"""

from __future__ import annotations

from typing import Any

import pandas as pd

from analysis import channels, plots
from analysis import compare as comparing
from analysis.report.inputs import Inputs, Runs
from analysis.report.writer import Writer, drawn
from analysis.roles import Roles

HEADING = "Incongruent stimuli"
OUTPUTS = (
    ("table", "incongruent_following", "Channel following per incongruent pair"),
    ("table", "incongruent_following_participants", "Channel following per participant and pair"),
    ("table", "incongruent_gee", "GEE: logit P(answer follows the face), bias-reduced SE"),
    ("figure", "incongruent_following", "Channel following per incongruent pair"),
    ("figure", "incongruent_distributions", "Response distribution of every incongruent stimulus"),
)
# The paper's Figures 7a and 7b: the two stimuli whose channels show opposite emotions.
PAPER_PAIRS = (("7a", "sad", "happy"), ("7b", "happy", "sad"))  # (figure, face, voice)


def write(writer: Writer, inp: Inputs) -> None:
    """Write channel following per pair with participant-level tests, the GEE, the figures."""
    fc, roles = inp.fc, inp.roles
    if fc.empty or inp.cm is None:
        return
    if not inp.support.supports("dominance"):
        writer.left_out(HEADING, "channel dominance", inp.support.left_out["dominance"])
        return
    inp.say("incongruent stimuli: sign-flip tests, bootstrap, GEE")
    writer.text(
        HEADING,
        "Share of answers that follow the face (pV), the voice (pA) or neither (pO). "
        "D = pV - pA is computed per participant and tested against 0 by an exact "
        "sign-flip permutation (the participant is the unit; Monte Carlo above 16 "
        "participants), Holm-corrected over the pairs; intervals are t (df = n - 1) "
        "and participant-bootstrap percentile. The GEE row estimates mean D from all "
        "answers, clustered by participant, with bias-reduced standard errors. This "
        "design has no unimodal baseline, so dominance is relative to how expressive "
        "each channel of this talking head is.",
    )
    inc = _incongruent(fc, roles)
    if inc.empty:
        for kind, name, caption in OUTPUTS:
            if kind == "table" or writer.figures:
                writer.skip(kind, name, caption, "no answers to incongruent stimuli yet")
        return
    by_p = channels.following_by_participant(inc, audio=roles.audio, visual=roles.visual)
    following = writer.table(
        "incongruent_following",
        lambda: channels.following_table(
            inc,
            by_p,
            n_resamples=inp.n_permutations,
            n_bootstrap=inp.n_bootstrap,
            rng=inp.rng["following"],
        ),
        "Channel following per incongruent pair",
    )
    _notes(writer, following, inc["participant"].nunique())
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
        lambda: drawn(
            (12, 4.5),
            plots.plot_following,
            channels.following_intervals(by_p),
            by_p,
            rng=inp.rng["plots"],
        ),
        "Channel following per incongruent pair.",
    )
    cm = inp.cm
    stimuli = inc[[roles.audio, roles.visual]].drop_duplicates()
    present = set(
        zip(stimuli[roles.audio].astype(str), stimuli[roles.visual].astype(str), strict=True)
    )
    pairs = [p for p in dict.fromkeys(zip(cm["audio"], cm["visual"], strict=True)) if p in present]
    for figure, face, voice in PAPER_PAIRS:
        if (voice, face) in present:
            writer.figure(
                f"incongruent_face_{face}_voice_{voice}",
                lambda face=face, voice=voice: drawn(
                    (5, 3.6),
                    plots.plot_response_distribution,
                    cm,
                    audio=voice,
                    visual=face,
                    colors=inp.colors,
                    annotate=True,
                ),
                f"Figure {figure}: distribution of the responses to face {face} / voice {voice}.",
            )
    writer.figure(
        "incongruent_distributions",
        lambda: distribution_grid(cm, pairs, inp.colors),
        "Response distribution of every incongruent stimulus (the paper's Figures "
        "7a and 7b are face sad / voice happy and face happy / voice sad).",
    )


def _incongruent(fc: pd.DataFrame, roles: Roles) -> pd.DataFrame:
    """Return the incongruent answers with only the columns this section reads.

    The whole row of 680,000 answers of a million was 57 MB and its copy on the way 140 MB;
    these columns are a few bytes an answer.
    """
    columns = ["participant", roles.audio, roles.visual, roles.context, "response"]
    kept = list(dict.fromkeys(c for c in columns if c is not None))
    return channels.incongruent_answers(fc[kept], audio=roles.audio, visual=roles.visual)


def _notes(writer: Writer, following: pd.DataFrame | None, n_people: int) -> None:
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


def distribution_grid(
    cm: pd.DataFrame, pairs: list[tuple[str, str]], colors: dict[str, str]
) -> Any:
    """Return a Figure with one response distribution panel per (audio, visual) pair."""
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


def compare(writer: Writer, runs: Runs) -> None:
    """Write the comparison of two runs' dominance (``avlab compare``)."""
    a, b, paired, rng = runs.a, runs.b, runs.paired, runs.rng
    roles = a.roles
    if not a.support.supports("dominance"):
        writer.left_out("Channel dominance", "channel dominance", a.support.left_out["dominance"])
        return

    def per_participant(inp: Inputs) -> pd.DataFrame:
        inc = _incongruent(inp.fc, roles)
        by_pair = channels.following_by_participant(inc, audio=roles.audio, visual=roles.visual)
        means = inc.groupby("participant")[["follow_visual", "follow_audio"]].mean()
        overall = pd.DataFrame(
            {
                "audio": "all incongruent",
                "visual": "",
                "participant": means.index,
                "D": (means["follow_visual"] - means["follow_audio"]).to_numpy(),
            }
        )
        by_pair = by_pair.assign(
            audio=by_pair["audio"].astype(str), visual=by_pair["visual"].astype(str)
        )
        return pd.concat([by_pair[["audio", "visual", "participant", "D"]], overall])

    writer.text(
        "Channel dominance",
        "Change in D = P(answer follows the face) - P(answer follows the voice) per "
        "incongruent pair and over all incongruent stimuli (participant means).",
    )
    writer.table(
        "compare_dominance",
        lambda: runs.noted(
            comparing.compare_participant_values(
                per_participant(a),
                per_participant(b),
                keys=["audio", "visual"],
                value="D",
                paired=paired,
                rng=rng,
            ),
        ),
        "Change in channel dominance D (B - A)",
    )
