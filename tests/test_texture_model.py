"""TextureModel's projection: the least squares of bias + gain x (mean + modes), exact for its own textures."""

import numpy as np

from aam.texture_model import TextureModel


def _model(seed=0, m=60, d=400, k=8):
    rng = np.random.default_rng(seed)
    textures = rng.normal(size=(m, k)) @ rng.normal(size=(k, d)) * 3 + rng.normal(size=d) + 0.2 * rng.normal(size=(m, d))
    return TextureModel.train(textures * 20 + 100, max_modes=k)


def test_textures_of_the_model_under_any_gain_and_bias_project_exactly():
    model = _model()
    rng = np.random.default_rng(1)
    b = rng.normal(size=(5, model.n_modes))
    gains, biases = rng.uniform(0.2, 30, 5), rng.uniform(-50, 200, 5)
    textures = np.array([g * model.instance(x) + c for x, g, c in zip(b, gains, biases)])
    np.testing.assert_allclose(model.project_many(textures), b, atol=1e-9)
    for t, x, g, c in zip(textures, b, gains, biases):
        got, (gain, bias) = model.project(t, return_photometric=True)
        np.testing.assert_allclose(got, x, atol=1e-9)
        assert abs(gain - g) < 1e-9 * g and abs(bias - c) < 1e-9 * (1 + abs(c))


def test_projection_is_the_least_squares_fit_of_the_basis():
    """A texture off the model (of a positive gain): the coefficients of ones, the mean and the modes that
    np.linalg.lstsq finds."""
    model = _model(seed=2)
    rng = np.random.default_rng(3)
    t = np.array([8 * model.instance(rng.normal(size=model.n_modes)) + 50 for _ in range(4)])
    t += rng.normal(size=t.shape) * 4
    basis = np.vstack([np.ones(model.mean.size), model.mean.ravel(), model.modes.reshape(model.n_modes, -1)]).T
    coef = np.linalg.lstsq(basis, t.reshape(4, -1).T, rcond=None)[0].T
    np.testing.assert_allclose(model.project_many(t), coef[:, 2:] / (coef[:, 1:2] * model.sigmas), rtol=1e-9)
