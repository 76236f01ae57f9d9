import warnings

import cv2
import numpy as np
import pytest

import aam
from aam.warp import PiecewiseAffineWarp, triangulate


def face_like_shape(n=40, seed=0):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, n // 2, endpoint=False)
    outer = np.stack([60 * np.cos(t), 75 * np.sin(t)], axis=1)
    inner = rng.uniform(-40, 40, (n - n // 2, 2))
    return np.vstack([outer, inner])


def smooth_image(h=480, w=640, seed=0):
    rng = np.random.default_rng(seed)
    img = rng.uniform(0, 255, (h // 16, w // 16)).astype(np.float32)
    return cv2.resize(img, (w, h), interpolation=cv2.INTER_CUBIC)


def posed(shape, angle, scale, shift, noise=0.0, seed=1):
    rng = np.random.default_rng(seed)
    r = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    return shape @ r.T * scale + shift + rng.normal(0, noise, shape.shape)


@pytest.fixture(scope="module")
def warp():
    return PiecewiseAffineWarp.from_shape(face_like_shape(), n_pixels=10000)


def test_frame_and_mask(warp):
    assert abs(warp.n_pixels - 10000) < 600
    assert warp.mask.shape == warp.frame_size[::-1]
    assert warp.mask.sum() == warp.n_pixels
    np.testing.assert_allclose(warp.barycentric.sum(axis=1), 1, atol=1e-9)
    assert warp.barycentric.min() >= -1e-9
    # the barycentric map reproduces the pixel positions on the reference shape itself
    np.testing.assert_allclose(warp.image_coordinates(warp.reference_shape), warp.pixels, atol=1e-9)


def test_agrees_with_skimage(warp):
    from skimage.transform import PiecewiseAffineTransform, warp as sk_warp

    image = smooth_image()
    target = posed(warp.reference_shape - 50, 0.3, 2.2, [320, 240], noise=1.0)
    ours = warp.sample(image, target)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        tform = PiecewiseAffineTransform()
        assert tform.estimate(warp.reference_shape, target)
    w, h = warp.frame_size
    theirs = sk_warp(image, tform, output_shape=(h, w), order=1, preserve_range=True)
    diff = np.abs(theirs[warp.mask] - ours)
    assert diff.mean() < 0.05 and diff.max() < 1.0


def test_sample_outside_image_is_zero(warp):
    image = np.full((100, 100), 200, np.float32)
    far = warp.reference_shape + 1000
    assert np.all(warp.sample(image, far) == 0)


def test_sample_multichannel(warp):
    image = np.dstack([smooth_image(seed=s) for s in range(3)])
    target = posed(warp.reference_shape - 50, -0.2, 1.5, [300, 250])
    tex = warp.sample(image, target)
    assert tex.shape == (warp.n_pixels, 3)
    np.testing.assert_allclose(tex[:, 1], warp.sample(image[:, :, 1].copy(), target), atol=1e-4)


def test_render_then_sample_reproduces_texture(warp):
    x, y = warp.pixels.T
    texture = (120 + 50 * np.sin(x / 9) + 40 * np.cos(y / 7)).astype(np.float32)
    target = posed(warp.reference_shape - 50, 0.25, 2.3, [320, 240], noise=0.5)
    image, painted = warp.render(texture, target, image_size=(640, 480))
    assert image.shape == (480, 640) and painted.any()
    back = warp.sample(image, target)
    inner = cv2.erode(warp.mask.astype(np.uint8), np.ones((3, 3), np.uint8))[warp.mask].astype(bool)
    err = np.abs(back - texture)[inner]
    assert err.mean() < 0.1 and err.max() < 1.0
    # rendering into an existing uint8 image keeps the dtype and the background
    bg = np.full((480, 640), 7, np.uint8)
    out, painted = warp.render(texture, target, image=bg)
    assert out.dtype == np.uint8 and np.all(out[~painted] == 7) and bg.max() == 7


def test_gradient_of_linear_texture_is_exact(warp):
    x, y = warp.pixels.T
    g = warp.gradient(3.0 * x - 2.0 * y + 5)
    # exact everywhere but on isolated pixels with no neighbour along an axis (gradient 0 there)
    # pixels whose both neighbours along an axis lie outside the mask
    padded = np.pad(warp.mask, 1)
    px, py = warp.pixels.astype(int).T + 1
    alone = np.stack([~padded[py, px - 1] & ~padded[py, px + 1], ~padded[py - 1, px] & ~padded[py + 1, px]], axis=1)
    assert alone.mean() < 0.01
    np.testing.assert_allclose(g[:, 0][~alone[:, 0]], 3.0, atol=1e-9)
    np.testing.assert_allclose(g[:, 1][~alone[:, 1]], -2.0, atol=1e-9)
    g2 = warp.gradient(np.stack([x, y], axis=1))          # multi-channel textures
    assert g2.shape == (warp.n_pixels, 2, 2)
    np.testing.assert_allclose(g2[:, 0, 0][~alone[:, 0]], 1.0, atol=1e-9)


def test_jacobian_matches_finite_differences(warp):
    rng = np.random.default_rng(0)
    basis = rng.normal(0, 1, (3, warp.n_points, 2))
    target = posed(warp.reference_shape, 0.1, 1.2, [10, 20])
    j = warp.jacobian(basis)
    eps = 1e-3
    for k in range(3):
        fd = (warp.image_coordinates(target + eps * basis[k]) - warp.image_coordinates(target)) / eps
        np.testing.assert_allclose(j[:, :, k], fd, atol=1e-6)


def _turns(points, triangles):
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


@pytest.mark.parametrize("seed", range(8))
def test_triangulate_gives_qhulls_delaunay_triangles(seed):
    """Points in general position (OpenCV's subdivision, checked); an ellipse's symmetric points in a
    square (fours on a circle, where OpenCV's triangles differ from Qhull's), and points in a square with
    one on its edge (Qhull's, as the check refuses both): Qhull's triangles every time, each in the same
    turn."""
    import scipy.spatial
    rng = np.random.default_rng(seed)
    cloud = rng.uniform(0, 1, (int(rng.integers(3, 200)), 2)) * 10.0 ** rng.integers(-3, 4) + rng.uniform(-5, 5)
    square = [[-90, -90], [90, -90], [90, 90], [-90, 90]]
    ties = np.vstack([face_like_shape(seed=seed)[:20], square])
    on_edge = np.vstack([face_like_shape(seed=seed), square, [[0, -90]]])
    for points in (cloud, ties, on_edge, face_like_shape(seed=seed)):
        triangles = triangulate(points)
        assert triangles.dtype == np.int32 and np.all(_turns(points, triangles) > 0)
        assert sorted(map(tuple, np.sort(triangles, axis=1))) == \
            sorted(map(tuple, np.sort(scipy.spatial.Delaunay(points).simplices, axis=1)))


@pytest.mark.parametrize("scale", [5e-324, 1e-300, 1e300, 1.7e308])
def test_triangulate_at_extreme_scales(scale):
    """Coordinates near the floats' ends (OpenCV refused them, their differences overflowed): the
    triangles of the same points at scale 1, without a warning."""
    points = face_like_shape()
    unit = points / np.abs(points).max()
    if scale < 1e-300:                   # subnormal: whole multiples of the least float
        unit = np.random.default_rng(0).choice(10_000, (40, 2), replace=False).astype(float)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        triangles = triangulate(unit * scale)
    expected = triangulate(unit)
    assert sorted(map(tuple, np.sort(triangles, axis=1))) == sorted(map(tuple, np.sort(expected, axis=1)))


def test_triangulating_points_in_general_position_does_not_import_scipy_spatial():
    """(The import takes 0.6-0.8 s, a seventh of a training on IMM.)"""
    import subprocess
    import sys
    code = ("import sys, numpy as np; from aam.warp import triangulate; "
            "t = triangulate(np.random.default_rng(0).uniform(0, 100, (68, 2))); "
            "print(len(t), 'scipy.spatial' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split()[1] == "False", out.stdout


def test_given_triangulation_and_errors():
    square = np.array([[0, 0], [40, 0], [40, 40], [0, 40], [20, 20]], float) + 2
    tris = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4]])       # leaves out one quarter
    w = PiecewiseAffineWarp(square, tris)
    assert not w.mask[30, 5] and w.mask[5, 20]
    with pytest.raises(aam.ShapeError, match="vertex indices"):
        PiecewiseAffineWarp(square, [[0, 1, 9]])
    with pytest.raises(aam.ShapeError, match="triangulate"):
        triangulate([[0, 0], [1, 1], [2, 2]])
    with pytest.raises(aam.ShapeError, match=r"expected \(5, 2\)"):
        w.sample(np.zeros((50, 50), np.float32), square[:4])
    with pytest.raises(aam.ShapeError, match="NaN"):
        w.sample(np.zeros((50, 50), np.float32), square * np.nan)
    with pytest.raises(aam.ImageError):
        w.sample(np.zeros((0, 50), np.float32), square)
