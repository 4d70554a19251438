"""Mixed-effects models of the identification answers, fitted by lme4 through ``Rscript``.

Python lays the answers out as one CSV (one row per answer and model) and a spec CSV (the
model's family and its lme4 formula); ``analysis/r/mixed_models.R`` fits every model and
writes JSON, which is read back here. The same script, the CSVs beside it, reproduces every
number when run by hand (``Rscript models.R`` in the report folder).

Models (crossed random intercepts for participants and items):

- ``correct``: logit P(answer = the category the carrier channel showed)
  ``~ audio * visual + (1 | participant) + (1 | item)``, over all answers;
- ``dominance``: logit P(answer = the voice's category) on incongruent answers, same formula;
- ``log_rt``: linear model of log(rt_ms) of correct answers, same formula.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.coding import same_text, text_of
from analysis.errors import InsufficientDataError

# The Rscript to run: a name looked up on PATH or a path (tests point it at nothing).
RSCRIPT = os.environ.get("AVLAB_RSCRIPT", "Rscript")
TIMEOUT_S = float(os.environ.get("AVLAB_RSCRIPT_TIMEOUT", "1800"))
INSTALL_HINT = "apt-get install r-base-core r-cran-lme4 (Debian/Ubuntu)"

COLUMNS = (
    "model",
    "term",
    "estimate",
    "se",
    "ci_low",
    "ci_high",
    "z_or_t",
    "p",
    "lrt_chisq",
    "lrt_df",
    "lrt_p",
    "n_obs",
    "n_participants",
    "n_items",
    "converged",
    "singular",
)
FORMULA = "y ~ audio * visual + (1 | participant) + (1 | item)"
FAMILIES = {"correct": "binomial", "dominance": "binomial", "log_rt": "gaussian"}


@dataclass(frozen=True)
class RNotFound:
    """Why the models could not be fitted: no Rscript, or lme4 missing."""

    reason: str


def script_text() -> str:
    """Return the text of the R script that fits the models."""
    return resources.files("analysis").joinpath("r", "mixed_models.R").read_text("utf-8")


def rscript() -> str | None:
    """Return the path of the Rscript to run, or None when there is none."""
    return shutil.which(RSCRIPT)


def model_data(
    answers: pd.DataFrame,
    *,
    audio: str,
    visual: str,
    intended: str,
    item: str = "trial",
) -> pd.DataFrame:
    """Lay the answers out for the three models: one row per answer and model.

    Parameters
    ----------
    answers : DataFrame
        Forced-choice answers with ``participant``, ``response``, ``rt_ms`` and the factors.
    audio, visual : str
        The channel factor columns (the fixed effects).
    intended : str
        The factor whose level is the right answer (the channel carrying the categories).
    item : str
        The column naming the stimulus (random intercept per item).

    Returns
    -------
    DataFrame
        Columns ``model, y, participant, item, audio, visual``; ``y`` is 0/1 for the
        logistic models and log(rt_ms) for ``log_rt`` (correct answers with rt_ms > 0).
        Answers without a response (timed out) are left out of every model.
    """
    # The columns read, before the rows: a copy of every column was 68 MB for a million.
    columns = list(
        dict.fromkeys(["participant", item, audio, visual, intended, "response", "rt_ms"])
    )
    answers = answers[columns]
    answered = answers.loc[answers["response"].notna() & answers["response"].astype(str).ne("")]
    # Categoricals of the text, not strings: a string column of a million answers is 60 MB,
    # a categorical 1 to 2 MB, and the CSV R reads is the same text.
    base = pd.DataFrame(
        {
            "participant": text_of(answered["participant"]),
            "item": text_of(answered[item]),
            "audio": text_of(answered[audio]),
            "visual": text_of(answered[visual]),
        }
    )
    response = text_of(answered["response"])
    correct = same_text(response, text_of(answered[intended])).astype(np.int8)
    parts = [_model_rows(base, "correct", correct)]
    incongruent = ~same_text(base["audio"], base["visual"])
    follows_voice = same_text(response[incongruent], base.loc[incongruent, "audio"])
    parts.append(_model_rows(base.loc[incongruent], "dominance", follows_voice.astype(np.int8)))
    rt = pd.to_numeric(answered["rt_ms"], errors="coerce")
    timed = correct.astype(bool) & rt.gt(0)
    parts.append(_model_rows(base.loc[timed], "log_rt", np.log(rt[timed])))
    out = pd.concat(parts, ignore_index=True)
    return out[["model", "y", "participant", "item", "audio", "visual"]]


def _model_rows(base: pd.DataFrame, model: str, y: pd.Series) -> pd.DataFrame:
    """Return ``base`` with the model's name (a categorical of every model's) and its y."""
    # A string column of 2 million names and its conversion to a categorical took 180 MB.
    names = pd.Categorical.from_codes(
        np.full(len(base), list(FAMILIES).index(model), dtype=np.int8), categories=list(FAMILIES)
    )
    return base.assign(model=names, y=y)


def spec_of(data: pd.DataFrame) -> pd.DataFrame:
    """Return the models that ``data`` can fit: model, family, formula.

    A model needs two participants, two items, an outcome that varies and both factors
    with two levels or more; the others are left out (and said so by the caller).
    """
    rows = []
    for model, family in FAMILIES.items():
        d = data.loc[data["model"] == model]
        if _fittable(d):
            rows.append({"model": model, "family": family, "formula": FORMULA})
    return pd.DataFrame(rows, columns=["model", "family", "formula"])


def _fittable(d: pd.DataFrame) -> bool:
    return (
        d["participant"].nunique() >= 2
        and d["item"].nunique() >= 2
        and d["y"].nunique() >= 2
        and d["audio"].nunique() >= 2
        and d["visual"].nunique() >= 2
    )


def write_inputs(folder: Path, data: pd.DataFrame, spec: pd.DataFrame) -> list[Path]:
    """Write ``models.R``, ``models_data.csv`` and ``models_spec.csv`` into ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = [folder / "models.R", folder / "models_data.csv", folder / "models_spec.csv"]
    paths[0].write_text(script_text(), encoding="utf-8")
    data.to_csv(paths[1], index=False, lineterminator="\n", float_format="%.17g")
    spec.to_csv(paths[2], index=False, lineterminator="\n")
    return paths


def fit(folder: Path) -> pd.DataFrame | RNotFound:
    """Run ``models.R`` on the CSVs in ``folder``; return the table, or why R could not.

    Raises
    ------
    InsufficientDataError
        When R ran and failed (its last lines of stderr are the message).
    """
    exe = rscript()
    if exe is None:
        return RNotFound(f"Rscript ({RSCRIPT}) was not found; install R and lme4: {INSTALL_HINT}")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "mixed_models.json"
        proc = subprocess.run(
            [exe, "--vanilla", "models.R", "models_data.csv", "models_spec.csv", str(out)],
            cwd=folder,
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
            check=False,
        )
        if proc.returncode != 0:
            tail = " ".join(proc.stderr.strip().splitlines()[-3:])
            if "there is no package called" in proc.stderr and "lme4" in proc.stderr:
                return RNotFound(f"R has no lme4 package; install it: {INSTALL_HINT}")
            raise InsufficientDataError(f"the mixed models failed in R: {tail}")
        result = json.loads(out.read_text(encoding="utf-8"))
    return table_of(result)


def table_of(result: dict) -> pd.DataFrame:
    """Return the rows of the R script's JSON as the ``mixed_models`` table."""
    table = pd.DataFrame(result["rows"], columns=list(COLUMNS))
    for column in COLUMNS[2:11]:
        table[column] = pd.to_numeric(table[column], errors="coerce").astype(float)
    table.attrs["versions"] = {"R": result.get("R"), "lme4": result.get("lme4")}
    table.attrs["messages"] = {m: v.get("messages", []) for m, v in result["models"].items()}
    return table


def rt_table(answers: pd.DataFrame, *, audio: str, visual: str, intended: str) -> pd.DataFrame:
    """Return median and IQR of rt_ms per audio x visual cell, correct answers only.

    Examples
    --------
    >>> df = pd.DataFrame({"audio": ["a", "a", "a"], "visual": ["a"] * 3,
    ...                    "response": ["a", "a", "b"], "rt_ms": [100, 300, 900]})
    >>> row = rt_table(df, audio="audio", visual="visual", intended="audio").iloc[0]
    >>> int(row["n"]), float(row["median_ms"]), float(row["iqr_ms"])
    (2, 200.0, 100.0)
    """
    answers = answers[list(dict.fromkeys([audio, visual, intended, "response", "rt_ms"]))]
    right = answers.loc[same_text(text_of(answers["response"]), text_of(answers[intended]))]
    rt = pd.to_numeric(right["rt_ms"], errors="coerce")
    frame = pd.DataFrame(
        {"audio": right[audio].astype(str), "visual": right[visual].astype(str), "rt": rt}
    ).dropna()
    if frame.empty:
        raise InsufficientDataError("no correct answer with a response time yet")
    grouped = frame.groupby(["audio", "visual"], sort=False)["rt"]
    q1, q3 = grouped.quantile(0.25), grouped.quantile(0.75)
    out = pd.DataFrame(
        {
            "n": grouped.size(),
            "median_ms": grouped.median(),
            "q1_ms": q1,
            "q3_ms": q3,
            "iqr_ms": q3 - q1,
        }
    ).reset_index()
    return out
