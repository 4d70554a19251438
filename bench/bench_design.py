"""Time planning the tutor study under max_run {audio: 1, visual: 1} against plain permutations.

Run from the project root: ``.venv/bin/python bench/bench_design.py [n_seeds]``. The baseline
draws the identification block's order with ``rng.permutation`` from the same per-block
generator (seeding included), i.e. what an unconstrained shuffle costs; the ratios say how much
the constraints and the rest of the plan add. The tight plans are checked as they are timed.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from avlab_core.definition import Definition, load_definition  # noqa: E402
from avlab_core.design import build_plan, max_run_length  # noqa: E402

TUTOR_MAX_RUN = "max_run: {audio: 3, visual: 3}"


def tutor(max_run: str) -> Definition:
    """Return the tutor definition with its identification block's max_run replaced."""
    text = (ROOT / "examples" / "tutor" / "experiment.yaml").read_text()
    return load_definition(text.replace(TUTOR_MAX_RUN, max_run))


def time_plans(defn: Definition, n_seeds: int, *, check_run: int | None = None) -> float:
    """Return seconds per build_plan over seeds 0..n_seeds-1; assert the run limit if given."""
    start = time.perf_counter()
    plans = [build_plan(defn, seed=s, participant_index=s) for s in range(n_seeds)]
    seconds = (time.perf_counter() - start) / n_seeds
    if check_run is not None:
        for plan in plans:
            order = [
                defn.trial(i.block, i.trial)
                for i in plan.items
                if i.block == "identification" and not i.practice
            ]
            assert all(max_run_length(order, f) <= check_run for f in ("audio", "visual"))
    return seconds


def main(n_seeds: int = 1000) -> None:
    """Print the time per plan for each setting, the baseline, and their ratios."""
    n_trials = 48
    start = time.perf_counter()
    for seed in range(n_seeds):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0,)))
        rng.permutation(n_trials)
    baseline = (time.perf_counter() - start) / n_seeds

    settings = {
        "max_run 1/1": time_plans(tutor("max_run: {audio: 1, visual: 1}"), n_seeds, check_run=1),
        "max_run 3/3 (tutor)": time_plans(tutor(TUTOR_MAX_RUN), n_seeds, check_run=3),
        "no max_run": time_plans(tutor("max_run: {}"), n_seeds),
    }
    print(f"tutor study, {n_seeds} seeds, {n_trials} identification trials")
    print(f"  baseline rng.permutation({n_trials}) {baseline * 1e3:9.3f} ms per order")
    for name, seconds in settings.items():
        print(
            f"  build_plan, {name:<20} {seconds * 1e3:9.3f} ms per plan"
            f"   ratio to baseline {seconds / baseline:6.0f}x"
        )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1000)
