"""The compiled loops (Cython, each module M's in M_loops.pyx beside it) against their numpy definitions."""

import cv2
import numpy as np
import pytest

import aam
from aam.features import n_channels
from aam.features.resize import area_resize, block_average
from aam.fitting.algorithms import LevelData, channel_products, row_rms, schur_steps
from aam.fitting.fitter import fit_levels
from aam.fitting.hypotheses import Point, Progress, Search, advance_hypotheses, mean_distances, step_limits
from aam.fitting.project_out import fit_single_start, project_out_levels
from aam.fitting.views import fit_region, level_view, start_views
from aam.geometry import apply_similarity, fit_similarity, fitted_scale
from aam.start_regression import regress_start, stage_features
from aam.texture_model import normalise_rows
from aam.warp.sampling import sample_texture, warp_maps

from conftest import SYNTHETIC


# -- numpy definitions (what the kernels replaced) -------------------------------

def warp_positions_numpy(warp, shapes):
    """(K, P, 2) positions of the frame's pixels on each shape, via the sparse barycentric matrix."""
    return np.stack([warp.image_coordinates(s) for s in shapes])


def normalise_rows_numpy(textures):
    flat = textures - textures.mean(axis=1, keepdims=True)
    std = np.sqrt(np.mean(flat * flat, axis=1, keepdims=True))
    return flat / np.where(std > 1e-12, std, 1.0)


def project_shapes_numpy(d, shapes, c, n_iter=2):
    k = len(shapes)
    t = shapes.mean(axis=1)
    u = (shapes - t[:, None]).reshape(k, -1)
    v = (u.reshape(k, -1, 2)[:, :, ::-1] * [1.0, -1.0]).reshape(k, -1)        # (u_y, -u_x)
    for i in range(n_iter + 1):
        inst = d.mean_flat + c @ d.scaled_modes
        ab = np.stack([np.sum(inst * u, axis=1), np.sum(inst * v, axis=1)], axis=1) / np.sum(inst * inst, axis=1)[:, None]
        if i == n_iter:
            break
        local = (ab[:, :1] * u + ab[:, 1:] * v) / np.sum(ab * ab, axis=1, keepdims=True)
        c = local @ d.unscaled_modes
    return c, np.hstack([ab, t])


def shapes_of_numpy(d, c, pose):
    inst = (d.mean_flat + c @ d.scaled_modes).reshape(len(c), -1, 2)
    a, b, tx, ty = (pose[:, i, None] for i in range(4))
    return np.stack([a * inst[..., 0] - b * inst[..., 1] + tx, b * inst[..., 0] + a * inst[..., 1] + ty], axis=2)


def compose_numpy(d, shapes, delta):
    k, n = len(shapes), d.warp.n_points
    vertex_affine = (shapes.reshape(k, -1) @ d.vertex_affine_map).reshape(k, n, 2, 2)
    step = (delta @ d.basis).reshape(k, n, 2)
    return shapes - np.einsum("knij,knj->kni", vertex_affine, step)


def regress_start_numpy(regressor, data, view, shape):
    """The start regression's stages as numpy steps (what aam.start_regression.regress_start replaced)."""
    c, pose = data.project_shape(shape[None], np.zeros((1, data.n_shape)))
    for R in regressor.stages:
        s = data.shape_of(c, pose)[0]
        texture = bilinear_numpy(view, warp_positions_numpy(data.warp, s[None])[0])
        x = normalise_rows_numpy(texture[None].astype(np.float64))[0] - data.template
        local = (data.mean_flat + c @ data.scaled_modes).reshape(-1, 2)
        moved = local + (x @ R[:-1] + R[-1]).reshape(-1, 2)
        c, pose = data.project_shape(apply_similarity(moved, pose[0])[None], c)
    return data.shape_of(c, pose)[0]


# -- fixtures ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def level_data():
    train = aam.load_dataset(SYNTHETIC / "train")
    model = aam.AAM.train(train.images[:20], train.shapes[:20], scales=(1.0,), frame_pixels=1500,
                          detector=False)
    return LevelData(model.levels[0], model.shape_model, n_shape=5, n_appearance=5)


def random_shapes(d, k, rng, spread=3.0):
    return d.warp.reference_shape[None] * rng.uniform(0.8, 1.2, (k, 1, 1)) + rng.normal(0, spread, (k, d.warp.n_points, 2)) + 40


# -- tests ---------------------------------------------------------------------------

def test_warp_maps_match_the_barycentric_matrix(level_data, rng):
    warp = level_data.warp
    shapes = random_shapes(level_data, 3, rng)
    n = warp.n_pixels
    out = np.empty((3 * n + 7, 2), np.float32)
    warp_maps(warp.pixel_vertices, warp.barycentric, shapes, out)
    np.testing.assert_allclose(out[:3 * n].reshape(3, n, 2), warp_positions_numpy(warp, shapes), atol=1e-4)
    assert np.all(out[3 * n:] == -10)                                   # padding lands outside any image
    # and sample() reads the image there: a linear ramp gives back the x coordinate
    ramp = np.tile(np.arange(300, dtype=np.float32), (300, 1))
    np.testing.assert_allclose(warp.sample(ramp, shapes), warp_positions_numpy(warp, shapes)[..., 0], atol=0.05)


def test_normalise_rows(rng):
    textures = rng.normal(3, 2, (4, 500)).astype(np.float32)
    textures[2] = 7.0                                                   # a constant row is only centred
    out = np.empty_like(textures)
    normalise_rows(textures, out)
    np.testing.assert_allclose(out, normalise_rows_numpy(textures.astype(np.float64)), atol=1e-5)
    assert np.all(out[2] == 0)
    np.testing.assert_allclose(out[[0, 1, 3]].mean(axis=1), 0, atol=1e-5)
    np.testing.assert_allclose(out[[0, 1, 3]].std(axis=1), 1, atol=1e-5)


def test_project_shapes_and_shapes_of(level_data, rng):
    d = level_data
    shapes = random_shapes(d, 6, rng)
    c0 = rng.normal(0, 0.5, (6, d.n_shape))
    c, pose = d.project_shape(shapes, c0)
    c_ref, pose_ref = project_shapes_numpy(d, shapes, c0)
    np.testing.assert_allclose(c, c_ref, atol=1e-9)
    np.testing.assert_allclose(pose, pose_ref, atol=1e-9)
    np.testing.assert_allclose(d.shape_of(c, pose), shapes_of_numpy(d, c, pose), atol=1e-9)
    # a model instance is recovered exactly: coordinates and pose round-trip
    c_true = rng.normal(0, 1, (2, d.n_shape))
    pose_true = np.array([[1.2, 0.3, 50.0, 60.0], [0.7, -0.2, 80.0, 40.0]])
    c_back, pose_back = d.project_shape(d.shape_of(c_true, pose_true), np.zeros_like(c_true), n_iter=6)
    np.testing.assert_allclose(c_back, c_true, atol=1e-6)
    np.testing.assert_allclose(pose_back, pose_true, atol=1e-6)


def test_compose_matches_the_dense_vertex_affine_map(level_data, rng):
    d = level_data
    shapes = random_shapes(d, 5, rng)
    delta = rng.normal(0, 0.3, (5, d.n_params))
    np.testing.assert_allclose(d.compose(shapes, delta), compose_numpy(d, shapes, delta), atol=1e-9)
    # composing with the zero step changes nothing
    np.testing.assert_allclose(d.compose(shapes, np.zeros_like(delta)), shapes, atol=1e-12)


def test_mean_distances(rng):
    a, b = rng.normal(size=(4, 9, 2)), rng.normal(size=(4, 9, 2))
    out = np.empty(4)
    mean_distances(a, b, out)
    np.testing.assert_allclose(out, np.linalg.norm(a - b, axis=2).mean(axis=1), rtol=1e-12)


def test_channel_products(rng):
    for n_ch in (2, 1):                                                 # igo, intensity
        grad = rng.normal(size=(3, 50, n_ch, 2)).astype(np.float32)
        r = rng.normal(size=(3, 50, n_ch)).astype(np.float32)
        out = np.empty((3, 100), np.float32)
        channel_products(grad.reshape(3, -1), r.reshape(3, -1), out)
        np.testing.assert_allclose(out.reshape(3, 50, 2), np.einsum("kpcd,kpc->kpd", grad, r), rtol=1e-5, atol=1e-6)


def test_row_rms(rng):
    a = rng.normal(2, 3, (4, 700)).astype(np.float32)
    out = np.empty(4)
    row_rms(a, out)
    np.testing.assert_allclose(out, np.sqrt(np.mean(a.astype(np.float64) ** 2, axis=1)), rtol=1e-6)


def test_advance_hypotheses_backtracks_converges_and_diverges(level_data, rng):
    """The step rule on four hypotheses: an accepted step, a rejected one, a
    zero step (converged) and a step that throws the shape away (diverged)."""
    d = level_data
    k = 4
    c0 = rng.normal(0, 0.3, (k, d.n_shape))
    pose0 = np.tile([d.ref_scale, 0.0, 60.0, 60.0], (k, 1))               # the frame's own scale
    c, pose = d.project_shape(d.shape_of(c0, pose0), c0)
    shapes = d.shape_of(c, pose)
    state = np.zeros((k, 0))
    point = Point(shapes, c, pose, state)
    best = Point(*(a.copy() for a in point))
    base = Point(*(a.copy() for a in point))
    base.shapes[1] += 1.5                                        # hypothesis 1's last accepted point differs
    best_cost = np.array([1.0, 1.0, 1.0, 1.0])
    step_length = np.array([0.5, 1.0, 1.0, 1.0])
    last_delta = np.zeros((k, d.n_params))
    last_delta[1, 4] = 0.4                                       # the step that led hypothesis 1 astray
    track = Progress(best_cost, last_delta, step_length, np.zeros(k, np.int64), np.ones(k, bool),
                     np.zeros(k, np.int64), np.zeros((k, 5)), np.zeros(k, bool), np.zeros(k, np.int64))
    delta = np.zeros((k, d.n_params))
    delta[0, 4] = 0.2                                            # a small shape step
    delta[1, 4] = 0.2
    delta[3, 0] = 1e3                                            # a huge similarity step
    cost = np.array([0.5, 2.0, 0.9, 0.8])                        # hypothesis 1 got worse
    before = shapes.copy()
    advance_hypotheses(np.arange(k), cost, delta, state, Search(point, best, base, track),
                       step_limits(1e-3, d.ref_scale), d.geometry)
    best_cost, last_delta, step_length, status, active, n_iter, costs, updated, stalled = track
    # accepted: the best and the base are the evaluated point, the step length doubles, the step is composed
    np.testing.assert_allclose(best.shapes[0], before[0])
    assert best_cost[0] == 0.5 and step_length[0] == 1.0 and status[0] == 0 and active[0]
    c_ref, pose_ref = d.project_shape(d.compose(before[:1], delta[:1]), best.c[:1])
    np.testing.assert_allclose(shapes[0], d.shape_of(np.clip(c_ref, -4, 4), pose_ref)[0], atol=1e-9)
    # rejected: back to the base, half the step, the best cost kept
    assert best_cost[1] == 1.0 and step_length[1] == 0.5 and active[1]
    c_ref, pose_ref = d.project_shape(d.compose(base.shapes[1:2], 0.5 * last_delta[1:2]), base.c[1:2])
    np.testing.assert_allclose(shapes[1], d.shape_of(np.clip(c_ref, -4, 4), pose_ref)[0], atol=1e-9)
    # a zero step: converged where it stands
    assert status[2] == 1 and not active[2]
    np.testing.assert_allclose(shapes[2], before[2], atol=1e-9)
    # thrown away: diverged, the shape left at its last point
    assert status[3] == 2 and not active[3] and not updated[3]
    assert np.isfinite(shapes).all()
    np.testing.assert_array_equal(n_iter, 1)
    np.testing.assert_array_equal(costs[:, 0], cost)
    np.testing.assert_array_equal(stalled, [0, 1, 0, 0])          # only hypothesis 1 did not gain


def test_advance_hypotheses_stops_a_fit_that_circles_its_minimum(level_data, rng):
    """After `patience` costs without a gain of `gain` over the best, a hypothesis ends on its best
    point; a cost that does gain resets the count."""
    d = level_data
    k = 2
    c = np.zeros((k, d.n_shape))
    pose = np.tile([d.ref_scale, 0.0, 60.0, 60.0], (k, 1))
    shapes = d.shape_of(c, pose)
    point = Point(shapes, c, pose, np.zeros((k, 0)))
    best = Point(*(a.copy() for a in point))
    best.shapes[:] += 0.5                                        # the best point lies elsewhere
    base = Point(*(a.copy() for a in point))
    track = Progress(np.array([1.0, 1.0]), np.zeros((k, d.n_params)), np.ones(k), np.zeros(k, np.int64),
                     np.ones(k, bool), np.zeros(k, np.int64), np.zeros((k, 5)), np.zeros(k, bool), np.array([2, 2]))
    delta = np.zeros((k, d.n_params))
    delta[:, 4] = 0.3                                            # steps that would move on
    cost = np.array([0.9995, 0.99])                             # 0.05% and 1% below the best
    advance_hypotheses(np.arange(k), cost, delta, point.state, Search(point, best, base, track),
                       step_limits(1e-3, d.ref_scale), d.geometry)
    status, active, stalled = track.status, track.active, track.stalled
    assert status[0] == 1 and not active[0] and stalled[0] == 3
    np.testing.assert_allclose(shapes[0], best.shapes[0])            # back on the best (now the evaluated) point
    assert status[1] == 0 and active[1] and stalled[1] == 0


def igo_numpy(gray):
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
    magnitude = np.sqrt(gx * gx + gy * gy)
    flat = magnitude < 1e-3
    magnitude[flat] = 1.0
    out = np.stack([gx / magnitude, gy / magnitude], axis=2)
    out[flat] = 0.0
    return out


@pytest.mark.parametrize("size", [(61, 47), (2, 2), (2, 9), (5, 3)])
def test_gradient_orientations_match_sobel(rng, size):
    gray = cv2.GaussianBlur(rng.uniform(0, 255, size).astype(np.float32), (0, 0), 1.0)
    gray[: size[0] // 2, : size[1] // 2] = 40.0                          # a flat patch: no orientation
    out = aam.features.compute_features(gray, "igo")
    ref = igo_numpy(gray)
    np.testing.assert_allclose(out, ref, atol=1e-4)
    np.testing.assert_array_equal(np.all(out == 0, axis=2), np.all(ref == 0, axis=2))
    unit = np.linalg.norm(out, axis=2)
    assert np.allclose(unit[unit > 0], 1, atol=1e-5)


def test_schur_steps_match_numpy_solve(rng):
    k, m, n_p = 4, 6, 9
    sd = rng.normal(size=(k, 200, n_p))
    a = np.linalg.qr(rng.normal(size=(200, m)))[0].T                    # orthonormal appearance rows
    sdtsd = np.einsum("kdi,kdj->kij", sd, sd)
    asd = np.einsum("md,kdi->kmi", a, sd)
    weights = rng.uniform(0.3, 1.0, m)
    vector = rng.normal(size=(k, m))
    shape_weight = np.r_[np.zeros(4), rng.uniform(0.1, 1.0, n_p - 4)]
    c = rng.normal(size=(k, n_p - 4))
    sdtr = rng.normal(size=(k, n_p))
    delta = np.empty((k, n_p))
    schur_steps(sdtsd, asd, weights, vector, shape_weight, c, sdtr, delta)
    asd_t = asd.transpose(0, 2, 1)
    hessian = sdtsd + np.diag(shape_weight) - asd_t @ (asd * weights[:, None])
    rhs = sdtr - (asd_t @ (weights * vector)[..., None])[..., 0]
    rhs[:, 4:] += shape_weight[4:] * c
    np.testing.assert_allclose(delta, np.linalg.solve(hessian, rhs[..., None])[..., 0], rtol=1e-9, atol=1e-12)
    # a singular system gives a non-finite step, not an exception
    schur_steps(np.zeros_like(sdtsd), np.zeros_like(asd), weights, vector, np.zeros(n_p), c, sdtr, delta)
    assert not np.isfinite(delta).all()


def bilinear_numpy(image, points):
    """Exact bilinear samples of (H, W, C) `image` at (P, 2) `points`, neighbours outside counting 0."""
    h, w = image.shape[:2]
    padded = np.zeros((h + 4, w + 4, image.shape[2]), image.dtype)
    padded[2:-2, 2:-2] = image
    x, y = points[:, 0] + 2, points[:, 1] + 2
    keep = (x > 0) & (x < w + 3) & (y > 0) & (y < h + 3)
    x, y = np.where(keep, x, 0), np.where(keep, y, 0)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    out = (padded[y0, x0] * (1 - fx) * (1 - fy) + padded[y0, x0 + 1] * fx * (1 - fy)
           + padded[y0 + 1, x0] * (1 - fx) * fy + padded[y0 + 1, x0 + 1] * fx * fy)
    return np.where(keep[:, None], out, 0).ravel()


@pytest.mark.parametrize("channels", [1, 2])
def test_sample_texture_is_bilinear_like_remap(level_data, rng, channels):
    """Inside, across the image's edges and wholly outside: exact bilinear samples, and within
    OpenCV's 1/32-pixel rounding of what warp.sample (cv2.remap) gives."""
    warp = level_data.warp
    image = cv2.GaussianBlur(rng.uniform(0, 1, (90, 110, channels)).astype(np.float32), (0, 0), 1.0)
    image = image.reshape(90, 110, channels)
    view = image if channels > 1 else image[:, :, 0]
    for shift in (40.0, -25.0, 70.0, 500.0):             # inside, off the top-left, off the bottom-right, off
        shape = warp.reference_shape * rng.uniform(0.8, 1.1) + rng.normal(0, 1.5, warp.reference_shape.shape) + shift
        out = np.empty(warp.n_pixels * channels, np.float32)
        sample_texture(image, warp.pixel_vertices, warp.barycentric, shape, out)
        np.testing.assert_allclose(out, bilinear_numpy(image, warp_positions_numpy(warp, shape[None])[0]), atol=1e-5)
        np.testing.assert_allclose(out, warp.sample(view, shape).ravel(), atol=0.01)


@pytest.mark.parametrize("regression", [False, True])
def test_compiled_project_out_takes_the_python_path(monkeypatch, regression):
    """The compiled single-start project-out fit (views, regression, levels:
    aam.fitting.project_out.fit_single_start) takes the path of the general loop
    (aam.fitting.fitter.fit_levels) with the same rule and the compiled bookkeeping,
    given the same samples (the general loop here samples with the compiled sampler
    instead of cv2.remap)."""
    train = aam.load_dataset(SYNTHETIC / "train")
    test = list(aam.load_dataset(SYNTHETIC / "test"))[:6]
    model = aam.AAM.train(train.images, train.shapes, detector=False,
                          start_regression={"n_samples": 5} if regression else False)
    fitter = model.fitter(method="poic")
    algos, scales, mean = fitter.algorithms, fitter.reference_scales, model.shape_model.mean
    box_rng = np.random.default_rng(5)
    starts = [model.shape_from_box(aam.evaluation.perturbed_box(truth, box_rng)) for _, truth in test]
    if regression:
        data = LevelData(model.levels[0], model.shape_model, model.start_regressor.n_shape, 0)
        form = model.start_regressor.compiled_form(data)

        def refine(view, shape):
            return model.start_regressor.refine(data, view, shape, form)
    else:
        form = aam.start_regression.StartRegressor.no_regression(algos[0].d)
        refine = None

    def run(general):
        out = []
        for (image, _), start in zip(test, starts):
            region = fit_region(image, start, scales[-1], mean)
            if general:
                out.append(fit_levels(algos, scales, refine, model.features, *region, start, 30, 0.2, 1, True))
            else:
                out.append(fit_single_start(project_out_levels(algos, scales, 0.2), form, mean, model.features,
                                            *region, start, 30, True))
        return out

    fast = run(general=False)
    with_remap = run(general=True)                        # the general loop, cv2.remap sampling

    def exact_sample(warp, image, shape, interpolation=None):
        view = image if image.ndim == 3 else image[:, :, None]
        shapes = np.asarray(shape, dtype=np.float64).reshape(-1, warp.n_points, 2)
        out = np.empty((len(shapes), warp.n_pixels * view.shape[2]), np.float32)
        for k, s in enumerate(shapes):
            sample_texture(np.ascontiguousarray(view, dtype=np.float32), warp.pixel_vertices, warp.barycentric, s,
                           out[k])
        out = out.reshape((len(shapes), warp.n_pixels) + image.shape[2:])
        return out[0] if np.ndim(shape) == 2 else out

    monkeypatch.setattr(aam.PiecewiseAffineWarp, "sample_shapes", exact_sample)      # what the fitting loops call
    slow = run(general=True)
    for a, b in zip(fast, slow):
        shape_a, history_a, costs_a, n_iter_a, status_a, _, (residual_a, appearance_a) = a
        shape_b, history_b, costs_b, n_iter_b, status_b, _, (residual_b, appearance_b) = b
        assert n_iter_a == n_iter_b and status_a == status_b
        np.testing.assert_allclose(shape_a, shape_b, atol=0.01)          # float32 sums in another order
        np.testing.assert_allclose(costs_a, costs_b, rtol=1e-4)
        # the compiled level ends on its best point and knows its residual and appearance there
        assert residual_a[0] == pytest.approx(residual_b[0], rel=1e-4)
        np.testing.assert_allclose(appearance_a, appearance_b, atol=1e-3)
        assert len(history_a) == len(history_b) == 1 + regression + sum(n_iter_a)
        for p, q in zip(history_a, history_b):                          # the start, regressed start, steps
            np.testing.assert_allclose(p, q, atol=0.01)
        np.testing.assert_allclose(history_a[-1], shape_a)
    # and the samplers' 1/32-pixel difference leaves the accuracy where it was
    errors = [np.mean([aam.evaluation.normalised_error(r[0], t) for r, (_, t) in zip(runs, test)])
              for runs in (fast, with_remap)]
    assert abs(errors[0] - errors[1]) < 0.003, errors
    # and a poic fit from a start is the compiled path
    result = model.fit(test[0][0], initial_shape=starts[0], method="poic", n_starts=1)
    np.testing.assert_array_equal(result.points, fast[0][0])


@pytest.mark.parametrize("k", [2, 3, 4, 5, 7])
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.float32, np.float64])
def test_block_average_is_inter_area(rng, k, dtype):
    image = rng.uniform(0, 250, (61, 83)).astype(dtype)
    x0, y0, height, width = 5, 3, (61 - 3) // k, (83 - 5 - 2) // k
    out = np.empty((height, width), np.float32)
    block_average(image[y0:], x0, k, 0.5, out)
    crop = image[y0:y0 + height * k, x0:x0 + width * k].astype(np.float32)
    ref = cv2.resize(crop, (width, height), interpolation=cv2.INTER_AREA)
    np.testing.assert_allclose(out, 0.5 * ref, rtol=1e-5, atol=1e-3)


@pytest.mark.parametrize("size", [(37, 45), (59, 64), (20, 64), (60, 31), (13, 9)])
def test_area_resize_is_inter_area(rng, size):
    src = rng.uniform(0, 255, (60, 64)).astype(np.float32)
    out = np.empty(size, np.float32)
    area_resize(src, out)
    ref = cv2.resize(src, size[::-1], interpolation=cv2.INTER_AREA)
    np.testing.assert_allclose(out, ref, atol=1e-3)


def test_fitted_scale_and_weighted_similarity(rng):
    source = rng.normal(size=(30, 2))
    target = source @ np.array([[0.3, 1.9], [-1.9, 0.3]]) + 40 + rng.normal(0, 0.05, (30, 2))
    a, b, _, _ = fit_similarity(source, target)
    assert fitted_scale(source, target) == pytest.approx(np.hypot(a, b), rel=1e-12)
    weights = rng.uniform(0.1, 2.0, 30)
    np.testing.assert_allclose(aam.geometry.fit_weighted_similarity(source, target, weights),
                               fit_similarity(source, target, weights), rtol=1e-12, atol=1e-12)
    a, b, tx, ty = aam.geometry.fit_weighted_similarity(np.ones((30, 2)), target, weights)   # degenerate
    assert np.isnan(a) and np.isnan(b) and np.isfinite([tx, ty]).all()


@pytest.fixture(scope="module")
def regressed():
    """A small model with a start regression, and its training set."""
    train = aam.load_dataset(SYNTHETIC / "train")
    return aam.AAM.train(train.images[:30], train.shapes[:30], detector=False,
                         start_regression={"n_samples": 4}), train


def test_regress_start_matches_the_numpy_stages(rng, regressed):
    model, train = regressed
    data = LevelData(model.levels[0], model.shape_model, model.start_regressor.n_shape, 0)
    for image, truth in list(train)[:3]:
        start = model.shape_from_box(aam.evaluation.perturbed_box(truth, rng, 0.1, 0.05))
        region, origin, block = fit_region(image, start, model.levels[-1].reference_scale, data.mean)
        view, offset, f = level_view(region, start, model.levels[0].reference_scale, data.mean, model.features,
                                      origin, block)
        s0 = (start - offset + 0.5) * f - 0.5
        fast = model.start_regressor.refine(data, view, s0)
        slow = regress_start_numpy(model.start_regressor, data, view, s0)
        assert np.abs(fast - s0).max() > 0.1                                    # it moved the start
        np.testing.assert_allclose(fast, slow, atol=1e-4)


def test_stage_features_of_views_of_many_sizes_are_each_starts_own(rng, regressed):
    """A batch of starts on views of different sizes (float64 and float32): each row is its own start
    moved by the stages (regress_start), then its normalised texture there less the template."""
    model, _ = regressed
    channels = n_channels(model.features)
    data = LevelData(model.levels[0], model.shape_model, model.start_regressor.n_shape, 0)
    form = model.start_regressor.compiled_form(data)
    mean = data.shape_of(np.zeros((1, data.n_shape)), np.array([[1.0, 0.0, 0.0, 0.0]]))[0]
    views, c, pose = [], np.zeros((6, data.n_shape)), np.zeros((6, 4))
    for k in range(6):
        h, w = 40 + 7 * k, 70 - 5 * k
        view = cv2.GaussianBlur(rng.uniform(0, 1, (h, w, channels)).astype(np.float32), (0, 0), 1.5)
        view = view.reshape(h, w, channels)
        views.append(view.astype(np.float64) if k % 2 else view)
        centre = np.array([w, h]) / 2 - mean.mean(axis=0) + rng.normal(0, 2, 2)
        pose[k] = [rng.uniform(0.9, 1.1), rng.normal(0, 0.05), *centre]
    dim = model.levels[0].texture.mean.size
    for stages in (form.stages, form.stages[:0]):                       # moved by the stages, or not
        out = np.empty((6, dim + 1), np.float32)
        c_out, pose_out = c.copy(), pose.copy()
        stage_features(views, data.warp.pixel_vertices, data.warp.barycentric, data.template, stages, form.basis,
                       form.geometry, c_out, pose_out, out)
        for k, view in enumerate(views):
            view = np.ascontiguousarray(view if view.ndim == 3 else view[:, :, None], dtype=np.float32)
            c_k, pose_k = c[k:k + 1].copy(), pose[k:k + 1].copy()
            if len(stages):
                regress_start(view, data.warp.pixel_vertices, data.warp.barycentric, data.template, stages,
                              form.basis, form.geometry, c_k, pose_k)
            np.testing.assert_allclose(c_out[k:k + 1], c_k, atol=1e-9)
            raw = np.empty(data.template.size, np.float32)
            sample_texture(view, data.warp.pixel_vertices, data.warp.barycentric, data.shape_of(c_k, pose_k)[0],
                           raw)
            np.testing.assert_allclose(out[k, :-1], normalise_rows_numpy(raw[None])[0] - data.template, atol=1e-5)
            assert out[k, -1] == 1.0
    with pytest.raises(ValueError, match=r"views\[1\] is empty"):
        stage_features([views[0], np.zeros((0, 5), np.float32)], data.warp.pixel_vertices, data.warp.barycentric,
                       data.template, form.stages, form.basis, form.geometry, c[:2].copy(), pose[:2].copy(),
                       np.empty((2, dim + 1), np.float32))


@pytest.mark.parametrize("features", ["igo", "intensity"])
def test_start_views_are_fit_region_then_level_view_bit_for_bit(rng, features):
    """The training's compiled start views (no GIL but to allocate) against the fitter's own two steps, on
    every gray dtype, from starts of every size (block 1 to 4), near the border and off the image."""
    data = aam.load_dataset(SYNTHETIC / "test")
    mean = aam.ShapeModel.train(data.shapes).mean
    fine, coarse = 90.0, 45.0
    for image, truth in list(data)[:3]:
        gray8 = aam.validation.gray_channel(image)
        grays = [gray8, gray8.astype(np.uint16) * 257 + rng.integers(0, 256, gray8.shape).astype(np.uint16),
                 (gray8 * 0.7).astype(np.float32)]
        centre = truth.mean(axis=0)
        starts = [(truth - centre) * s + centre + rng.normal(0, 20, 2) for s in (0.2, 0.6, 1.0, 1.5, 2.5)]
        starts += [truth + [-centre[0], 0.0], truth + 5000.0]          # at the left border; off the image
        for gray in grays:
            views = start_views(gray, starts, fine, coarse, mean, features)
            for start, (view, offset, f) in zip(starts, views):
                region, origin, block = fit_region(gray, start, fine, mean)
                expected = level_view(region, start, coarse, mean, features, origin, block)
                assert view.dtype == expected[0].dtype and np.array_equal(view, expected[0])
                assert np.array_equal(offset, expected[1]) and np.array_equal(f, expected[2])
    with pytest.raises(aam.ShapeError, match="starts"):
        start_views(gray8, [truth[:10]], fine, coarse, mean, features)
    with pytest.raises(aam.ShapeError, match="starts"):
        start_views(gray8, [np.full_like(truth, np.nan)], fine, coarse, mean, features)
    with pytest.raises(aam.ImageError, match="NaN or inf"):
        start_views(np.full((64, 64), np.nan, np.float32), [truth], fine, coarse, mean, features)
    with pytest.raises(aam.ImageError, match="smaller than 2 x 2"):
        start_views(gray8[:1, :1], [truth], fine, coarse, mean, features)
