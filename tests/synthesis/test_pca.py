"""PCA of FAP streams: variance kept, reconstruction, sign convention."""

import numpy as np
import pytest

from synthesis.pca import fit_pca


def _data(rng: np.random.Generator) -> np.ndarray:
    latent = rng.normal(size=(2000, 3)) * np.array([50.0, 20.0, 5.0])
    mixing = rng.normal(size=(3, 12))
    return latent @ mixing + rng.normal(scale=0.1, size=(2000, 12)) + 7.0


def test_keeps_the_fewest_components_for_the_variance() -> None:
    data = _data(np.random.default_rng(1))
    pca = fit_pca(data, explained=0.99)
    assert pca.variance_ratio.sum() >= 0.99
    assert fit_pca(data, explained=float(pca.variance_ratio[:-1].sum())).components.shape[0] < len(
        pca.variance_ratio
    )
    assert pca.components.shape[0] <= 3


def test_components_are_orthonormal_and_reconstruct() -> None:
    data = _data(np.random.default_rng(2))
    pca = fit_pca(data, explained=0.9999)
    np.testing.assert_allclose(
        pca.components @ pca.components.T, np.eye(len(pca.components)), atol=1e-10
    )
    residual = data - pca.reconstruct(pca.project(data))
    assert residual.var() / data.var() < 1e-3


def test_sign_makes_the_largest_loading_positive() -> None:
    pca = fit_pca(_data(np.random.default_rng(3)))
    for row in pca.components:
        assert row[np.abs(row).argmax()] > 0


def test_explained_must_be_a_share() -> None:
    with pytest.raises(ValueError):
        fit_pca(np.zeros((5, 2)), explained=1.5)
