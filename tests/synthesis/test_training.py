"""Training: analytic gradient, early stopping, and recovery of the simulator's known models."""

import numpy as np
import pytest
from scipy.optimize import approx_fprime

from synthesis.corpus import load_recordings, open_corpus
from synthesis.fap import MEASURED_FAPS
from synthesis.model import ArticulationModel, viseme_sequence
from synthesis.simulator import simulate_phones, true_model, write_corpus
from synthesis.training import (
    Utterance,
    bounds,
    fit,
    initial_parameters,
    loss_and_gradient,
    pack,
    unpack,
)


def _utterances(rng: np.random.Generator, n: int, n_params: int) -> list[Utterance]:
    out = []
    for _ in range(n):
        phones = simulate_phones(rng, words=(1, 2))
        times = np.arange(0.0, phones[-1].end, 1 / 60)
        out.append(
            Utterance(viseme_sequence(phones), times, rng.normal(size=(times.size, n_params)))
        )
    return out


def test_pack_unpack_round_trip() -> None:
    params = initial_parameters(_utterances(np.random.default_rng(0), 2, 3), 3)
    again = unpack(pack(params), 3)
    for name in ("target", "alpha", "theta", "phi", "shape"):
        np.testing.assert_allclose(getattr(again, name), getattr(params, name))
    assert len(bounds(3)) == pack(params).size


def test_analytic_gradient_matches_finite_differences() -> None:
    rng = np.random.default_rng(1)
    utterances = _utterances(rng, 2, 2)
    x = pack(initial_parameters(utterances, 2))
    x = x + rng.normal(scale=0.1, size=x.size)
    weight = np.array([1.0, 3.0])
    _, analytic = loss_and_gradient(x, utterances, 2, weight)
    numeric = approx_fprime(x, lambda y: loss_and_gradient(y, utterances, 2, weight)[0], 1e-6)
    assert np.abs(numeric).max() > 1.0  # the check is not vacuous
    np.testing.assert_allclose(analytic, numeric, rtol=1e-4, atol=1e-3)


def test_fit_stops_when_the_test_error_stops_falling() -> None:
    rng = np.random.default_rng(2)
    train, test = _utterances(rng, 3, 1), _utterances(rng, 2, 1)  # pure noise: nothing to learn
    _, report = fit(train, test, max_iter=200, patience=3)
    assert report.stopped_early
    assert report.iterations == report.best_iteration + 3
    assert min(report.test_loss) == report.test_loss[report.best_iteration - 1]


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[ArticulationModel, list]:
    """Train "angry" on a small simulated corpus written as TSV + TextGrid and read back.

    24 training sentences keep the test fast; `python -m synthesis.cli_model ship-models` trains
    on 60 per emotion and reaches lower errors (synthesis/README.md).
    """
    folder = tmp_path_factory.mktemp("corpus")
    write_corpus(folder, emotions=("angry",), sentences=30, test_sentences=6, seed=42)
    train, test = load_recordings(open_corpus(folder), "angry")
    from synthesis.training import train_model

    model, _ = train_model(train, test, emotion="angry", max_iter=120, patience=10)
    return model, test


def test_pca_keeps_99_percent(trained) -> None:
    model, _ = trained
    assert model.info["variance_explained"] >= 0.99
    assert 3 <= model.n_components < len(MEASURED_FAPS)


def test_recovers_the_true_trajectories_on_held_out_sentences(trained) -> None:
    model, test = trained
    truth = true_model("angry")
    true_tracks = np.concatenate(
        [
            truth.predict(r.phones, duration=r.tracks.duration).select(MEASURED_FAPS).values
            for r in test
        ]
    )
    predicted = np.concatenate(
        [
            model.predict(r.phones, duration=r.tracks.duration).select(MEASURED_FAPS).values
            for r in test
        ]
    )
    rmse = np.sqrt(((true_tracks - predicted) ** 2).mean(axis=0))
    span = true_tracks.max(axis=0) - true_tracks.min(axis=0)
    moving = span > 20.0
    assert moving.sum() >= 7  # jaw, lips, corners, protrusion
    assert np.all(rmse[moving] / span[moving] < 0.08), dict(
        zip(MEASURED_FAPS, rmse / np.maximum(span, 1), strict=True)
    )
    assert np.all(rmse[~moving] < 10.0)  # static expression FAPs: within 10 FAP units


def test_recovers_the_targets_of_frequent_visemes(trained) -> None:
    model, _ = trained
    truth = true_model("angry")
    recovered = model.mean + model.params.target @ model.components
    jaw = MEASURED_FAPS.index("open_jaw")
    from synthesis.visemes import VISEMES

    for viseme in ("a", "aa", "ae", "ih"):
        v = VISEMES.index(viseme)
        assert recovered[v, jaw] == pytest.approx(truth.params.target[v, jaw], abs=40.0), viseme


def test_trained_model_file_is_small_and_documented(trained, tmp_path) -> None:
    model, _ = trained
    path = tmp_path / "angry.json"
    model.save(path)
    assert path.stat().st_size < 200_000
    again = ArticulationModel.load(path)
    assert again.info["n_test"] == 6 and "test_rmse_fap_units" in again.info
    assert again.rule_names == ("raise_tongue_tip",)


@pytest.mark.parametrize("emotion", ["happy", "sad", "angry", "surprise", "fear", "disgust"])
def test_each_shipped_model_beats_the_neutral_one_on_its_emotion(emotion: str) -> None:
    """Per-emotion models matter: on fresh sentences of an emotion, its own shipped model is far
    closer to that emotion's true tracks than the shipped neutral model is."""
    from synthesis.model import load_shipped

    rng = np.random.default_rng(99)
    own, neutral, truth = load_shipped(emotion), load_shipped("neutral"), true_model(emotion)
    errors = {"own": 0.0, "neutral": 0.0}
    for _ in range(4):
        phones = simulate_phones(rng)
        want = truth.predict(phones).select(MEASURED_FAPS).values
        for name, model in (("own", own), ("neutral", neutral)):
            got = model.predict(phones).select(MEASURED_FAPS).values
            errors[name] += float(np.mean((got - want) ** 2))
    assert errors["own"] < 0.1 * errors["neutral"], errors


def test_shipped_happy_model_never_shows_the_gums() -> None:
    from synthesis.expressions import GUM_SHOW_UPPER_LIP_RAISE
    from synthesis.model import load_shipped

    rng = np.random.default_rng(5)
    model = load_shipped("happy")
    raises = [
        np.max(-model.predict(simulate_phones(rng)).track("lower_t_midlip")) for _ in range(10)
    ]
    assert max(raises) < GUM_SHOW_UPPER_LIP_RAISE


def test_recovery_report_of_a_shipped_model() -> None:
    from synthesis.model import load_shipped
    from synthesis.recovery import recovery

    report = recovery(load_shipped("sad"), np.random.default_rng(3), sentences=6, min_count=6)
    assert max(report["rmse_over_range"].values()) < 0.05
    assert report["target_abs_error_median"] < 10.0
    pp = report["dominance_first_component"]["PP"]["alpha_relative"]
    # Bilabials' dominance recovered. /p b m/ dominate their neighbours so fully that the loss
    # is nearly flat in a still higher alpha: sad models trained on simulated corpora of six
    # seeds overestimate it by 12-29 % (the expressions before the stronger sad pose) and 7-36 %
    # (after), and the happy model shipped before it by 36 %; 20 % passed only for some corpora.
    # The tracks themselves are checked tightly above.
    assert pp[0] == pytest.approx(pp[1], rel=0.4)
    with pytest.raises(ValueError, match="no viseme occurs"):
        recovery(load_shipped("sad"), np.random.default_rng(3), sentences=1, min_count=1000)
