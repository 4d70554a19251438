"""Benchmark the analysis on a synthetic export of 1,000,000 answers.

Prints (1) the confusion matrix time against a bare ``pandas.crosstab`` on the same frame
(target: ratio <= 1.5), (2) the time of the whole report, permutation tests and figures
included (target: < 60 s on the 2-core machine), and its peak memory (target: < 500 MB),
(3) ``avlab compare`` of the export with itself and (4) ``avlab plan`` on it, each as a
ratio to the report's time, and (5) the mixed-effects models (lme4 through Rscript) on
100,000 of the answers, with whether every fit converged (per model: the terms whose fit did
not, a singular fit, lme4's messages). The report (``read_export`` and ``build``) runs in
a child process of its own, so that its peak resident memory (``VmHWM``) is the report's
alone, not the simulation's; the imports' share is printed beside it. The report's time is
measured without R (its models are timed on their own in (5)). Run from the project root:

    .venv/bin/python bench/bench_analysis.py [--answers 1000000] [--keep DIR]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from analysis import mixed  # noqa: E402
from analysis.confusion import confusion_table  # noqa: E402
from analysis.definition import read_definition  # noqa: E402
from analysis.io import read_export  # noqa: E402
from analysis.report import build  # noqa: E402
from analysis.report.comparison import build_comparison  # noqa: E402
from analysis.report.planning import plan_export  # noqa: E402
from analysis.roles import resolve_roles  # noqa: E402
from analysis.synthetic import simulate_study  # noqa: E402

DEFINITION = ROOT / "examples" / "tutor" / "experiment.yaml"
RATIO_TARGET = 1.5
REPORT_TARGET_S = 60.0
PEAK_TARGET_MB = 500.0


def _fixture_writer():
    # The export writer lives with the test fixture that uses it; load it by path.
    path = ROOT / "tests" / "analysis" / "make_fixture.py"
    spec = importlib.util.spec_from_file_location("make_fixture", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.write_export


def best_of(repeats: int, run) -> float:
    """Return the shortest wall time of ``repeats`` calls of ``run``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> int:
    """Build the export, time the confusion matrix and the report, print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--answers", type=int, default=1_000_000)
    parser.add_argument("--keep", type=Path, help="write the export and report here")
    parser.add_argument("--seed", type=int, default=20261211)
    parser.add_argument("--simulations", type=int, default=1000, help="plan: studies per N")
    parser.add_argument("--glmm-answers", type=int, default=100_000, help="answers the GLMMs fit")
    args = parser.parse_args()
    definition = read_definition(DEFINITION)
    per_participant = 48 + 3 + 2
    n_participants = -(-args.answers // per_participant)
    work = args.keep or Path(tempfile.mkdtemp(prefix="avlab-bench-"))
    export = work / "export"

    start = time.perf_counter()
    answers, participants = simulate_study(
        definition, n_participants=n_participants, rng=np.random.default_rng(args.seed)
    )
    _fixture_writer()(export, answers, participants, DEFINITION)
    print(
        f"synthetic export: {len(answers):,} answers, {n_participants:,} participants "
        f"({time.perf_counter() - start:.1f} s to simulate and write)"
    )

    start = time.perf_counter()
    study = read_export(export)
    read_s = time.perf_counter() - start
    print(f"read_export: {read_s:.2f} s")

    fc = study.answers.loc[study.answers["kind"] == "forced_choice"]
    labels = ["neutral", "happy", "sad", "angry"]
    ours = best_of(5, lambda: confusion_table(fc, labels=labels))
    bare = best_of(5, lambda: pd.crosstab([fc["audio"], fc["visual"]], fc["response"]))
    ratio = ours / bare
    print(
        f"confusion matrix on {len(fc):,} answers: {ours * 1000:.1f} ms; "
        f"bare pandas.crosstab: {bare * 1000:.1f} ms; ratio {ratio:.2f} "
        f"(target <= {RATIO_TARGET}) {'OK' if ratio <= RATIO_TARGET else 'OVER'}"
    )
    ours_ctx = best_of(3, lambda: confusion_table(fc, labels=labels, context="situation"))
    bare_ctx = best_of(
        3, lambda: pd.crosstab([fc["situation"], fc["audio"], fc["visual"]], fc["response"])
    )
    print(
        f"confusion by context: {ours_ctx * 1000:.1f} ms; crosstab {bare_ctx * 1000:.1f} ms; "
        f"ratio {ours_ctx / bare_ctx:.2f}"
    )

    report = run_report(export, work / "report", args.seed)
    report_s, peak = report["build_s"], report["peak_mb"]
    print(
        f"whole report: {report_s:.1f} s ({report['files']} files; read_export + report "
        f"{report['read_s'] + report_s:.1f} s) (target < {REPORT_TARGET_S:.0f} s) "
        f"{'OK' if report_s < REPORT_TARGET_S else 'OVER'}"
    )
    print(
        f"report's peak memory (VmHWM of the process that reads the export and builds the "
        f"report): {peak:.0f} MB, of which {report['imports_mb']:.0f} MB the interpreter "
        f"and libraries before reading; after read_export {report['read_mb']:.0f} MB "
        f"(target < {PEAK_TARGET_MB:.0f} MB) {'OK' if peak < PEAK_TARGET_MB else 'OVER'}"
    )
    roles = resolve_roles(study.definition)
    start = time.perf_counter()
    build_comparison(study, study, work / "compare", roles=roles, seed=args.seed)
    compare_s = time.perf_counter() - start
    print(
        f"compare (the export with itself): {compare_s:.1f} s, {compare_s / report_s:.2f} x report"
    )
    start = time.perf_counter()
    plan_export(export, work / "plan", simulations=args.simulations, seed=args.seed)
    plan_s = time.perf_counter() - start
    print(
        f"plan ({args.simulations} studies per test and N = 5..200): {plan_s:.1f} s, "
        f"{plan_s / report_s:.2f} x report"
    )
    glmm(fc, args.glmm_answers, work / "glmm")
    met = ratio <= RATIO_TARGET and report_s < REPORT_TARGET_S and peak < PEAK_TARGET_MB
    return 0 if met else 1


def peak_mb() -> float:
    """Return this process's peak resident memory so far in MB.

    Linux's ``VmHWM``, the high-water mark of this program's own memory: ``ru_maxrss``
    keeps the parent's size across fork and exec (the bench's child reported the
    simulation's 242 MB of a small run before it had read anything).
    """
    try:
        status = Path("/proc/self/status").read_text()
    except OSError:  # not Linux: ru_maxrss, bytes on macOS, KiB elsewhere
        scale = 2**20 if sys.platform == "darwin" else 1024
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / scale
    kib = next(line.split()[1] for line in status.splitlines() if line.startswith("VmHWM:"))
    return int(kib) / 1024


def run_report(export: Path, out: Path, seed: int) -> dict:
    """Build the report in a child process; return its times, steps and peak memory."""
    child = subprocess.run(
        [sys.executable, __file__, "--report-only", str(export), str(out), str(seed)],
        check=True,
        capture_output=True,
        text=True,
    )
    lines = child.stdout.splitlines()
    for line in lines[:-1]:
        print(line)
    return json.loads(lines[-1])


def report_only(export: Path, out: Path, seed: int) -> None:
    """Read the export and build its report (R left out); print the steps, then a JSON line."""
    imports_mb = peak_mb()
    start = time.perf_counter()
    study = read_export(export)
    read_s, read_mb = time.perf_counter() - start, peak_mb()
    steps: list[tuple[str, float, float]] = []
    start = time.perf_counter()

    def progress(message: str) -> None:
        steps.append((message, time.perf_counter() - start, peak_mb()))

    mixed.RSCRIPT = str(out.parent / "no-Rscript")  # the models are timed on their own
    files = build(study, out, roles=resolve_roles(study.definition), seed=seed, progress=progress)
    build_s = time.perf_counter() - start
    ends = [(at, mb) for _, at, mb in steps[1:]] + [(build_s, peak_mb())]
    for (message, at, _), (end, mb) in zip(steps, ends, strict=True):
        print(f"  {end - at:6.2f} s  peak {mb:5.0f} MB by its end  {message}")
    summary = {
        "read_s": read_s,
        "build_s": build_s,
        "files": len(files),
        "imports_mb": imports_mb,
        "read_mb": read_mb,
        "peak_mb": peak_mb(),
    }
    print(json.dumps(summary))


def glmm(fc: pd.DataFrame, n_answers: int, folder: Path) -> None:
    """Time the three mixed models (12 lme4 fits with their LRTs) on ``n_answers`` answers."""
    if mixed.rscript() is None:
        print(f"mixed models: not timed, {mixed.INSTALL_HINT}")
        return
    people = fc["participant"].drop_duplicates()
    per = max(1, len(fc) // len(people))
    part = fc.loc[fc["participant"].isin(people.iloc[: -(-n_answers // per)])].iloc[:n_answers]
    data = mixed.model_data(part, audio="audio", visual="visual", intended="audio")
    spec = mixed.spec_of(data)
    mixed.write_inputs(folder, data, spec)
    start = time.perf_counter()
    table = mixed.fit(folder)
    glmm_s = time.perf_counter() - start
    rows = {m: int((data["model"] == m).sum()) for m in spec["model"]}
    converged = isinstance(table, pd.DataFrame) and bool(table["converged"].all())
    print(
        f"mixed models on {len(part):,} answers ({', '.join(f'{m} {n:,}' for m, n in rows.items())}"
        f" rows): {glmm_s:.1f} s in Rscript (all converged: {converged})"
    )
    if isinstance(table, pd.DataFrame):
        for model, part_rows in table.groupby("model", sort=False):
            failed = part_rows.loc[~part_rows["converged"].astype(bool), "term"].tolist()
            singular = bool(part_rows["singular"].astype(bool).any())
            messages = table.attrs.get("messages", {}).get(model, [])
            print(
                f"  {model}: {'converged' if not failed else 'not converged: ' + ', '.join(failed)}"
                f"{'; singular (a variance at 0)' if singular else ''}"
                + (f"; lme4: {' | '.join(messages)}" if messages else "")
            )


if __name__ == "__main__":
    if sys.argv[1:2] == ["--report-only"]:
        report_only(Path(sys.argv[2]), Path(sys.argv[3]), int(sys.argv[4]))
        raise SystemExit(0)
    raise SystemExit(main())
