"""The model-side click commands: simulate a corpus, train a model on it."""

from click.testing import CliRunner

from synthesis.cli_model import simulate_corpus, train_model_command
from synthesis.model import ArticulationModel


def test_simulate_then_train(tmp_path) -> None:
    runner = CliRunner()
    corpus = tmp_path / "corpus"
    result = runner.invoke(
        simulate_corpus,
        [
            str(corpus),
            "--emotion",
            "fear",
            "--sentences",
            "5",
            "--test-sentences",
            "2",
            "--markers",
            "c3d",
            "--labels",
            "csv",
        ],
    )
    assert result.exit_code == 0, result.output
    assert len(list((corpus / "fear").glob("*.c3d"))) == 5
    out = tmp_path / "fear.json"
    result = runner.invoke(
        train_model_command,
        [
            str(corpus),
            "--emotion",
            "fear",
            "--out",
            str(out),
            "--max-iter",
            "5",
            "--max-components",
            "4",
        ],
    )
    assert result.exit_code == 0, result.output
    model = ArticulationModel.load(out)
    assert model.emotion == "fear"
    assert model.n_components == 4
    assert "simulated corpus" in model.info["source"]
