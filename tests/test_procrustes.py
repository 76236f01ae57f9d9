import numpy as np
import pytest

import aam
from aam.geometry import (apply_similarity, compose_similarity, fit_similarities, fit_similarity, invert_similarity,
                          similarity_matrix)
from aam.procrustes import align, generalized_procrustes


def random_similarity(rng):
    s = rng.uniform(0.3, 3.0)
    th = rng.uniform(-np.pi, np.pi)
    return np.array([s * np.cos(th), s * np.sin(th), *rng.uniform(-100, 100, 2)])


def test_align_recovers_known_similarity():
    rng = np.random.default_rng(0)
    for _ in range(20):
        src = rng.normal(0, 10, (30, 2))
        params = random_similarity(rng)
        dst = apply_similarity(src, params)
        aligned, est = align(src, dst)
        np.testing.assert_allclose(est, params, atol=1e-9)
        np.testing.assert_allclose(aligned, dst, atol=1e-8)


def test_align_with_noise_is_least_squares():
    rng = np.random.default_rng(1)
    src = rng.normal(0, 10, (50, 2))
    params = random_similarity(rng)
    dst = apply_similarity(src, params) + rng.normal(0, 0.5, (50, 2))
    aligned, est = align(src, dst)
    best = np.sum((aligned - dst) ** 2)
    for _ in range(50):      # no nearby similarity does better
        p = est + rng.normal(0, 1e-3, 4)
        assert np.sum((apply_similarity(src, p) - dst) ** 2) >= best - 1e-9


def test_no_reflection():
    rng = np.random.default_rng(2)
    src = rng.normal(0, 1, (20, 2))
    mirrored = src * [-1, 1]
    aligned, (a, b, _, _) = align(src, mirrored)
    assert a * a + b * b < 0.5            # a reflection cannot be explained: the fit shrinks
    assert np.abs(aligned - mirrored).max() > 0.1


def test_weights_ignore_outlier():
    rng = np.random.default_rng(3)
    src = rng.normal(0, 10, (20, 2))
    params = random_similarity(rng)
    dst = apply_similarity(src, params)
    dst[0] += 500
    w = np.ones(20)
    w[0] = 0
    _, est = align(src, dst, weights=w)
    np.testing.assert_allclose(est, params, atol=1e-8)


def test_matrix_inverse_compose():
    rng = np.random.default_rng(4)
    p, q = random_similarity(rng), random_similarity(rng)
    pts = rng.normal(0, 5, (10, 2))
    np.testing.assert_allclose(apply_similarity(apply_similarity(pts, p), invert_similarity(p)), pts, atol=1e-9)
    np.testing.assert_allclose(apply_similarity(pts, compose_similarity(p, q)),
                               apply_similarity(apply_similarity(pts, p), q), atol=1e-9)
    m = similarity_matrix(p)
    np.testing.assert_allclose(pts @ m[:, :2].T + m[:, 2], apply_similarity(pts, p), atol=1e-9)


def test_bad_input():
    with pytest.raises(aam.ShapeError, match="degenerate"):
        align(np.ones((5, 2)), np.random.default_rng(0).normal(size=(5, 2)))
    with pytest.raises(aam.ShapeError, match="target"):
        align(np.zeros((5, 2)), np.zeros((4, 2)))
    with pytest.raises(aam.ShapeError, match="not finite"):
        align([[0, 0], [1, np.nan]], [[0, 0], [1, 1]])
    with pytest.raises(aam.ShapeError, match=r"shapes\[1\]"):
        generalized_procrustes([np.eye(3, 2), np.eye(4, 2)])
    with pytest.raises(aam.ShapeError, match="at least 2"):
        generalized_procrustes([np.eye(3, 2)])
    with pytest.raises(aam.ShapeError, match=r"shapes\[1\].*degenerate"):
        generalized_procrustes([np.random.default_rng(0).normal(size=(5, 2)), np.zeros((5, 2))])


def test_gpa_of_transformed_copies_recovers_the_shape():
    rng = np.random.default_rng(5)
    base = rng.normal(0, 1, (15, 2))
    shapes = [apply_similarity(base, random_similarity(rng)) for _ in range(12)]
    res = generalized_procrustes(shapes)
    assert res.converged
    for a in res.aligned:
        np.testing.assert_allclose(a, res.mean, atol=1e-8)
    assert abs(np.linalg.norm(res.mean) - 1) < 1e-12
    np.testing.assert_allclose(res.mean.mean(axis=0), 0, atol=1e-12)
    # the mean is the base up to a similarity
    aligned, _ = align(base, res.mean)
    np.testing.assert_allclose(aligned, res.mean, atol=1e-8)


def test_gpa_converges_on_imm(imm_shapes):
    shapes = list(imm_shapes.values())
    assert len(shapes) == 240
    res = generalized_procrustes(shapes)
    assert res.converged and res.n_iter < 50
    # each aligned shape is closer to the mean than its raw normalised form is
    resid = np.sqrt(np.mean(np.sum((res.aligned - res.mean) ** 2, axis=2), axis=1))
    assert resid.max() < 0.05          # in units of the unit-norm mean (points ~0.13 from centre)
    # aligning again to the mean changes nothing: a fixed point
    again = generalized_procrustes(list(res.aligned))
    np.testing.assert_allclose(again.mean, res.mean, atol=1e-6)


def test_similarities_fitted_in_one_pass_are_each_fit_similarity_bit_for_bit():
    rng = np.random.default_rng(3)
    sources = rng.normal(size=(50, 68, 2)) * rng.uniform(0.1, 100, size=(50, 1, 1)) + rng.normal(size=(50, 1, 2))
    target = rng.normal(size=(68, 2))
    each = np.array([fit_similarity(s, target) for s in sources])
    assert np.array_equal(fit_similarities(sources, target), each)
    sources[7] = 3.0                           # all points coincide
    with pytest.raises(aam.ShapeError, match=r"sources\[7\].*degenerate"):
        fit_similarities(sources, target)
