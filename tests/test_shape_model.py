import copy

import numpy as np
import pytest

import aam
from aam.shape_model import ShapeModel, similarity_basis
from aam.geometry import apply_similarity
from conftest import imm_person


@pytest.fixture(scope="module")
def imm_model(imm_shapes):
    train = [s for n, s in imm_shapes.items() if imm_person(n) <= 30]
    return ShapeModel.train(train, variance=0.98)


def toy_shapes(n=40, seed=0):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    shapes = []
    for _ in range(n):
        rx, ry, bump = rng.normal([2, 1, 0], [0.2, 0.1, 0.1])
        s = np.stack([rx * np.cos(t) + bump * np.cos(3 * t), ry * np.sin(t)], axis=1)
        th = rng.uniform(-0.5, 0.5)
        shapes.append(apply_similarity(s, [40 * np.cos(th), 40 * np.sin(th), *rng.uniform(50, 150, 2)]))
    return shapes


def test_project_instance_round_trip():
    model = ShapeModel.train(toy_shapes(), n_modes=3)
    rng = np.random.default_rng(1)
    for _ in range(10):
        c = rng.normal(0, 1, model.n_modes)
        pose = [rng.uniform(20, 80), rng.uniform(-20, 20), *rng.uniform(0, 200, 2)]
        c_back, pose_back = model.project(model.instance(c, pose))
        np.testing.assert_allclose(c_back, c, atol=1e-8)
        np.testing.assert_allclose(pose_back, pose, atol=1e-8)


def test_compiled_projection_matches_the_alternation():
    """project() runs a compiled loop where the model allows it; the Python
    alternation it replaced (taken with per-point weights; uniform weights
    change nothing) gives the same answer, and a model whose mean is
    off-centre (a stranger's file) takes the Python path."""
    model = ShapeModel.train(toy_shapes(), n_modes=3)
    assert model.projection_arrays() is not None
    rng = np.random.default_rng(2)
    points = model.instance(rng.normal(0, 1, model.n_modes), [50, 10, 90, 70]) + rng.normal(0, 0.5, (16, 2))
    c, pose = model.project(points)
    c_ref, pose_ref = model.project(points, weights=np.ones(len(points)))
    np.testing.assert_allclose(c, c_ref, atol=1e-9)
    np.testing.assert_allclose(pose, pose_ref, atol=1e-9)
    off_centre = copy.deepcopy(model.pca)
    off_centre.mean = off_centre.mean + 0.01
    shifted = ShapeModel(off_centre)
    assert shifted.projection_arrays() is None
    assert np.isfinite(shifted.project(points)[0]).all()


def test_modes_orthonormal_and_free_of_similarity():
    model = ShapeModel.train(toy_shapes(), variance=0.999)
    e = model.modes.reshape(model.n_modes, -1)
    np.testing.assert_allclose(e @ e.T, np.eye(model.n_modes), atol=1e-10)
    sim = model.similarity_basis()
    np.testing.assert_allclose(sim @ sim.T, np.eye(4), atol=1e-12)
    assert np.abs(e @ sim.T).max() < 1e-10
    assert np.all(np.diff(model.sigmas) <= 0)


def test_similarity_basis_spans_similarities():
    rng = np.random.default_rng(2)
    shape = rng.normal(0, 1, (10, 2))
    sim = similarity_basis(shape)
    moved = apply_similarity(shape, [1.3, 0.4, 2.0, -1.0]).ravel()
    d = moved - shape.ravel()
    np.testing.assert_allclose(sim.T @ (sim @ d), d, atol=1e-10)


def test_variance_and_mahalanobis():
    shapes = toy_shapes(200, seed=3)
    model = ShapeModel.train(shapes, variance=0.95)
    assert model.explained_variance_ratio.sum() >= 0.95
    d = np.array([model.mahalanobis(s) for s in shapes])
    # squared Mahalanobis of training data averages to the number of modes
    assert abs(np.mean(d ** 2) - model.n_modes) < 0.2 * model.n_modes
    weird = model.instance(np.full(model.n_modes, 6.0), [40, 0, 100, 100])
    assert model.mahalanobis(weird) > 3 * np.sqrt(model.n_modes)
    maha, resid = model.plausibility(shapes[0])
    assert resid < 1.0 and maha < 5


def test_bad_input():
    model = ShapeModel.train(toy_shapes(), n_modes=2)
    with pytest.raises(aam.ShapeError, match="expected 16 points"):
        model.project(np.zeros((15, 2)))
    with pytest.raises(aam.ShapeError, match="degenerate"):
        model.project(np.zeros((16, 2)))
    with pytest.raises(aam.ShapeError, match="not finite"):
        model.project(np.full((16, 2), np.nan))
    with pytest.raises(aam.ShapeError, match="modes"):
        model.instance(np.zeros(5))


def test_imm_held_out_reconstruction(imm_shapes, imm_model):
    """Persons 01-30 train, 31-40 test: held-out shapes are explained well."""
    test = [s for n, s in imm_shapes.items() if imm_person(n) > 30]
    assert len(test) == 60
    errors = []
    for s in test:
        c, pose = imm_model.project(s)
        recon = imm_model.instance(c, pose)
        errors.append(np.mean(np.linalg.norm(recon - s, axis=1)))
    errors = np.array(errors)
    print(f"IMM held-out reconstruction: {imm_model.n_modes} modes, mean point error "
          f"{errors.mean():.2f} px, max {errors.max():.2f} px")
    # faces are ~200 px across; reconstructions are within a few pixels
    assert errors.mean() < 3.0
    assert errors.max() < 6.0
    # and the held-out shapes are plausible
    maha = np.array([imm_model.mahalanobis(s) for s in test])
    assert np.median(maha) < 2 * np.sqrt(imm_model.n_modes)
