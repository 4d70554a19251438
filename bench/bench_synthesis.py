"""Time the model side of stimulus synthesis: trajectories, a model's prediction, training.

    .venv/bin/python bench/bench_synthesis.py             # synthesis and a small training run
    .venv/bin/python bench/bench_synthesis.py --sentences 60   # training on a corpus that size

Synthesis is a 10 s utterance at 60 frames/s. Every figure is the median of repeats, printed next
to a baseline measured in the same run on the same machine: one bare ``numpy.exp`` over an array
of the size the model works on (frames x segments x parameters), so that the ratio says how many
"exp passes" the model costs wherever it runs.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable

import numpy as np

from synthesis.acoustics import Constriction
from synthesis.articulation import VisemeParameters
from synthesis.coarticulation import trajectory
from synthesis.corpus import load_recordings, open_corpus
from synthesis.face import (
    FaceSettings,
    animate,
    blend_expression,
    expression_weight,
    speech_end,
)
from synthesis.lipsync import enforce_closures
from synthesis.model import frame_times, load_shipped, segments_of, viseme_sequence
from synthesis.phones import Phone
from synthesis.simulator import simulate_phones, write_corpus
from synthesis.training import train_model
from synthesis.visemes import viseme_or_silence

FPS = 60.0
SECONDS = 10.0


def median_seconds(work: Callable[[], object], repeats: int) -> float:
    """Return the median wall time of work() over repeats, after one warm-up call."""
    work()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        work()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def ten_second_utterance(rng: np.random.Generator) -> list[Phone]:
    """Return simulated Swedish phones lasting at least SECONDS, cut to end at SECONDS."""
    phones: list[Phone] = []
    offset = 0.0
    while offset < SECONDS:
        sentence = simulate_phones(rng, words=(6, 8))
        phones += [Phone(p.symbol, p.start + offset, p.end + offset) for p in sentence]
        offset = phones[-1].end
    return [p for p in phones if p.start < SECONDS]


def _widened(params: VisemeParameters, n_params: int) -> VisemeParameters:
    """Return the first n_params parameter sets, repeating columns if the model has fewer."""
    columns = [k % params.target.shape[1] for k in range(n_params)]
    return params.take(columns)


def bench_synthesis(repeats: int) -> None:
    """Print trajectory and predict times for 10 s at 60 fps against a bare exp baseline."""
    rng = np.random.default_rng(0)
    phones = ten_second_utterance(rng)
    times = frame_times(SECONDS, FPS)
    model = load_shipped("neutral")
    sequence = viseme_sequence(phones)
    n_segments = sequence.centre.size
    for n_params, label in ((10, "trajectory, 10 parameters"), (None, "trajectory, all modelled")):
        if n_params is None:
            params = VisemeParameters.concat(
                [model.params, *([model.rules] if model.rules else [])]
            )
        else:
            params = _widened(model.params, n_params)
        segments = segments_of(sequence, params)
        size = times.size * n_segments * params.target.shape[1]
        block = rng.normal(size=size)
        base = median_seconds(lambda b=block: np.exp(b), repeats)
        took = median_seconds(lambda s=segments: trajectory(times, s), repeats)
        print(
            f"{label:<34} {took * 1e3:7.2f} ms   baseline exp {base * 1e3:6.2f} ms   "
            f"ratio {took / base:5.1f}   ({times.size} frames x {n_segments} segments x "
            f"{params.target.shape[1]} parameters)"
        )
    took = median_seconds(lambda: model.predict(phones, fps=FPS, duration=SECONDS), repeats)
    print(
        f"{'ArticulationModel.predict, 23 FAPs':<34} {took * 1e3:7.2f} ms   "
        f"real-time factor {took / SECONDS:.5f}"
    )
    # The living face on top of two predictions (neutral and emotional): blend, motion,
    # blinks, closures; its ratio is against one predict measured just above.
    emotional = load_shipped("happy")
    neutral = model.predict(phones, fps=FPS, duration=SECONDS)
    happy = emotional.predict(phones, fps=FPS, duration=SECONDS)
    accents = [(t, 0.5) for t in np.arange(0.4, SECONDS, 0.7)]
    closures = _closures(phones)

    def living() -> object:
        weight = expression_weight(neutral.times, speech_end(phones), FaceSettings())
        blended = blend_expression(neutral, happy, weight)
        return enforce_closures(animate(blended, phones, accents=accents), closures)

    face = median_seconds(living, repeats)
    print(
        f"{'living face layers (10 s, 30 tracks)':<34} {face * 1e3:7.2f} ms   "
        f"ratio to one predict {face / took:5.2f}   ({len(closures)} closures)"
    )


def _closures(phones: list[Phone]) -> list[Constriction]:
    """Take every /p b m/ of the simulated utterance as a constriction over its segment."""
    return [
        Constriction(i, p.symbol, "PP", p.start, p.end, None, False, True)
        for i, p in enumerate(phones)
        if viseme_or_silence(p.symbol) == "PP"
    ]


def bench_training(sentences: int) -> None:
    """Print the time to simulate, read and train one emotion on a simulated corpus."""
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        write_corpus(folder, emotions=("happy",), sentences=sentences, test_sentences=10, seed=1)
        written = time.perf_counter() - start
        start = time.perf_counter()
        train, test = load_recordings(open_corpus(folder), "happy")
        loaded = time.perf_counter() - start
    model, report = train_model(train, test, emotion="happy")
    frames = sum(r.tracks.values.shape[0] for r in train)
    per_iteration = report.seconds / max(report.iterations, 1)
    print(f"simulate + write corpus ({sentences} sentences)  {written:7.2f} s")
    print(f"read files + extract FAPs                {loaded:7.2f} s")
    print(
        f"train happy: {len(train)} sentences, {frames} frames, {model.n_components} components  "
        f"{report.seconds:7.2f} s   {report.iterations} iterations ({per_iteration * 1e3:.0f} ms "
        f"each), best at {report.best_iteration}"
    )


def main() -> None:
    """Run the benchmarks named on the command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--sentences", type=int, default=30, help="training corpus size")
    parser.add_argument("--no-training", action="store_true")
    args = parser.parse_args()
    bench_synthesis(args.repeats)
    if not args.no_training:
        bench_training(args.sentences)


if __name__ == "__main__":
    main()
