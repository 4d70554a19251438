"""Build the tests/data/export_tutor/ fixture: the paper's Table 1 and Table 2 as an export.

Run ``.venv/bin/python tests/analysis/make_fixture.py`` from the project root to rewrite it.
The counts come from tests/data/paper/ (copied from the shared paper folder): every (audio,
visual) column of Table 1 has 30 answers, spread here over 10 participants x 3 situations;
Table 2's choices are 2/10, 9/10 and 5/10 for the bimodal clip (happy, angry, sad). Three
extra presentations carry an exclusion rule, so that dropping them gives Table 1 again.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from analysis.definition import read_definition  # noqa: E402
from analysis.synthetic import identification_design, simulate_study  # noqa: E402

PAPER = ROOT / "tests" / "data" / "paper"
DEFINITION = ROOT / "examples" / "tutor" / "experiment.yaml"
FIXTURE = ROOT / "tests" / "data" / "export_tutor"
N_PARTICIPANTS = 10
TABLE2_BIMODAL = {"happy": 2, "angry": 9, "sad": 5}
COMMENTS = {
    "p02": "Den glada läraren såg konstig ut.",
    "p05": "Arg var tydligast.",
    "p09": "Roligt test!",
}
EXTRA_EXCLUDED = [
    ("p01", "target_not_played_to_end"),
    ("p04", "target_not_played_to_end"),
    ("p07", "autoplay_blocked"),
]


def paper_responses(
    design: pd.DataFrame, counts: pd.DataFrame, *, n_participants: int, rng: np.random.Generator
) -> np.ndarray:
    """Spread each Table 1 column's 30 answers over participants x situations at random."""
    responses = np.empty((n_participants, len(design)), dtype=object)
    for (audio, visual), cell in counts.groupby(["audio", "visual"], sort=False):
        labels = np.repeat(cell["response"].to_numpy(), cell["count"].to_numpy())
        columns = np.flatnonzero((design["audio"] == audio) & (design["visual"] == visual))
        if len(labels) != n_participants * len(columns):
            raise ValueError(
                f"cell {audio}/{visual}: {len(labels)} answers, expected "
                f"{n_participants * len(columns)}"
            )
        responses[:, columns] = rng.permutation(labels).reshape(n_participants, len(columns))
    return responses.astype(str)


def paper_study(rng: np.random.Generator) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Return the answers and participants of the paper's two tests."""
    definition = read_definition(DEFINITION)
    design = identification_design(definition)
    counts = pd.read_csv(PAPER / "table1_counts.csv")
    responses = paper_responses(design, counts, n_participants=N_PARTICIPANTS, rng=rng)
    answers, participants = simulate_study(
        definition, n_participants=N_PARTICIPANTS, rng=rng, responses=responses
    )
    pairwise = answers["kind"] == "pairwise"
    for pair, k in TABLE2_BIMODAL.items():
        rows = answers.index[pairwise & (answers["pair"] == pair)]
        bimodal = rng.permutation(np.arange(len(rows)) < k)
        chosen = np.where(bimodal, f"{pair}_bimodal", f"{pair}_unimodal")
        answers.loc[rows, ["response", "chosen"]] = np.column_stack([chosen, chosen])
        answers.loc[rows, "chosen_condition"] = np.where(bimodal, "bimodal", "unimodal")
        answers.loc[rows, "first"] = np.where(
            np.arange(len(rows)) % 2 == 0, f"{pair}_bimodal", f"{pair}_unimodal"
        )
    question = answers["kind"] == "question"
    would_use = question & (answers["trial"] == "would_use")
    answers.loc[would_use, "response"] = ["yes"] * 8 + ["no"] * 2
    comment = question & (answers["trial"] == "comments")
    answers.loc[comment, "response"] = answers.loc[comment, "participant"].map(COMMENTS).fillna("")
    participants["gender"] = ["female", "male"] * (N_PARTICIPANTS // 2)
    extra = []
    for participant, rule in EXTRA_EXCLUDED:
        row = (
            answers.loc[
                (answers["participant"] == participant) & (answers["kind"] == "forced_choice")
            ]
            .iloc[0]
            .copy()
        )
        row["excluded"] = rule
        row["response"] = "angry"
        if rule == "target_not_played_to_end":
            row["played_to_end"] = "false"
        else:
            row["autoplay_blocked"] = "true"
        extra.append(row)
    answers = pd.concat([answers, pd.DataFrame(extra)], ignore_index=True)
    return answers, participants


def write_export(
    out_dir: Path, answers: pd.DataFrame, participants: pd.DataFrame, definition: Path
) -> None:
    """Write an export folder: answers.csv, participants.csv, experiment.yaml, manifest."""
    out_dir.mkdir(parents=True, exist_ok=True)
    answers.to_csv(out_dir / "answers.csv", index=False)
    participants.to_csv(out_dir / "participants.csv", index=False)
    shutil.copyfile(definition, out_dir / "experiment.yaml")
    files = {}
    for name, rows in (
        ("answers.csv", len(answers)),
        ("participants.csv", len(participants)),
        ("experiment.yaml", None),
    ):
        digest = hashlib.sha256((out_dir / name).read_bytes()).hexdigest()
        files[name] = {"sha256": digest, **({"rows": rows} if rows is not None else {})}
    manifest = {"experiment": str(answers["experiment"].iloc[0]), "files": files}
    (out_dir / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")


def main() -> None:
    """Rewrite tests/data/export_tutor/ from the paper's tables (seed 20261211)."""
    answers, participants = paper_study(np.random.default_rng(20261211))
    write_export(FIXTURE, answers, participants, DEFINITION)
    print(f"wrote {FIXTURE} ({len(answers)} answers)")


if __name__ == "__main__":
    main()
