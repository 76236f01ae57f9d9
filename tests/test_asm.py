"""Active Shape Model: profile statistics, search, Mahalanobis clamp, files, input checks."""

import json
import zipfile

import numpy as np
import pytest

import aam
from aam.asm import ASM, load_asm, normalised_profiles, profile_rows, sample_profiles
from aam.asm.search import fit_shape, search
from aam.evaluation import normalised_error, perturbed_box
from aam.model_file import write_model_file

from conftest import SYNTHETIC, shared_path


@pytest.fixture(scope="module")
def synthetic():
    return aam.load_dataset(SYNTHETIC / "train"), aam.load_dataset(SYNTHETIC / "test")


@pytest.fixture(scope="module")
def asm(synthetic):
    train, _ = synthetic
    return ASM.train(train.images, train.shapes)


@pytest.fixture(scope="module")
def starts(synthetic):
    _, test = synthetic
    rng = np.random.default_rng(2024)
    return [perturbed_box(s, rng) for s in test.shapes]


# -- (a) profile statistics on a known edge -------------------------------------

def _step_images(n=4, size=160):
    """Vertical step edges (dark left, bright right) between columns e-1 and e,
    so at x = e - 1/2; landmarks on the edge, one open contour top to bottom."""
    rng = np.random.default_rng(0)
    images, shapes = [], []
    for i in range(n):
        e = 70 + 5 * i
        img = np.full((size, size), 40, np.uint8)
        img[:, e:] = 200
        ys = np.sort(rng.uniform(30, 130, 9))
        ys[0], ys[-1] = 30 + i, 130 - i
        images.append(img)
        shapes.append(np.stack([np.full(9, e - 0.5), ys], axis=1))
    return images, shapes


def test_normalised_profiles_of_a_step():
    samples = np.array([[5.0, 5, 5, 9, 9, 9, 9]])
    g = normalised_profiles(samples, 3)
    assert g.shape == (1, 4, 3)
    np.testing.assert_allclose(g[0, 1], [0, 1, 0])                   # centred on the step
    np.testing.assert_allclose(g[0, 3], [0, 0, 0])                   # flat: zero, not NaN
    np.testing.assert_allclose(normalised_profiles(samples * 10 + 3, 3), g)   # gain and offset drop out


@pytest.mark.filterwarnings("ignore:invalid value")     # the landmark boxes have zero width
def test_profile_model_of_a_step_edge():
    images, shapes = _step_images()
    L = 7
    asm = ASM.train(images, shapes, levels=2, profile_length=L, search_length=3,
                    contours=[(tuple(range(9)), False)], face_size=None)
    rows = profile_rows(asm.contours, 9)
    # the contour runs down the image, so the normal (tangent turned by +90 degrees) points to -x:
    # bright to dark, a negative derivative
    _, normals = sample_profiles(images[0].astype(np.float32), shapes[0], np.array([1.0, 0.0]), rows, 0, L)
    np.testing.assert_allclose(normals, [[-1.0, 0.0]] * 9, atol=1e-12)
    for mean in asm.profile_means:
        assert mean.shape == (9, L)
        assert np.all(np.argmax(np.abs(mean), axis=1) == L // 2)    # peaks at the landmark
        assert np.all(mean[:, L // 2] < 0)                          # with the sign of the edge
        np.testing.assert_allclose(np.abs(mean).sum(axis=1), 1.0, atol=1e-9)
    # the images are resampled to the (median) reference scale, which blurs the step a little,
    # but most of the finest profile is still at its centre, and it is nearly symmetric
    assert np.all(asm.profile_means[0][:, L // 2] < -0.6)
    np.testing.assert_allclose(asm.profile_means[0], asm.profile_means[0][:, ::-1], atol=0.1)
    # every single profile sampled is normalised
    g, _ = sample_profiles(images[1].astype(np.float32), shapes[1], np.array([1.0, 0.0]), rows, 3, L)
    np.testing.assert_allclose(np.abs(g).sum(axis=2), 1.0, atol=1e-9)
    # the search finds the edge again from a shifted start
    start = shapes[2] + [4.0, 0.0]
    result = asm.fit(images[2], initial_shape=start)
    assert np.abs(result.points[:, 0] - shapes[2][:, 0]).max() < 0.5


def test_isolated_points_get_two_axis_profiles(synthetic):
    train, test = synthetic
    contours = [c for c in aam.landmarks.IBUG68_CONTOURS if 30 not in c[0]] + [((30,), False)]
    rows = profile_rows(contours, 68)
    # point 30 (nose tip) and the other nose-bridge points left without a contour
    assert 30 in rows["isolated"]
    assert len(rows["point"]) == 68 + len(rows["isolated"])
    model = ASM.train(train.images[:30], train.shapes[:30], contours=contours)
    assert model.profile_means[0].shape[0] == len(rows["point"])
    image, truth = test[0]
    result = model.fit(image, box=aam.evaluation.bounding_box(truth))
    assert normalised_error(result.points, truth) < 0.05


def test_compiled_search_matches_the_numpy_definition(synthetic):
    """aam.asm.search.search against sample_profiles + the Mahalanobis cost, rows with isolated points."""
    _, test = synthetic
    image, truth = test[0]
    gray = aam.validation.as_gray(image)
    contours = [c for c in aam.landmarks.IBUG68_CONTOURS if 30 not in c[0]]
    rows = profile_rows(contours, 68)
    n_rows, k, L = len(rows["point"]), 3, 7
    rng = np.random.default_rng(5)
    mean = rng.normal(0, 0.1, (n_rows, L))
    a = rng.normal(size=(n_rows, L, L))
    icov = np.einsum("rij,rkj->rik", a, a) + np.eye(L)
    points = truth + rng.normal(0, 2, (68, 2))
    rot = np.array([np.cos(0.3), np.sin(0.3)])
    prof, normals = sample_profiles(gray, points, rot, rows, k, L)
    diff = prof - mean[:, None]
    cost = np.einsum("rdi,rij,rdj->rd", diff, icov, diff)
    best = cost.argmin(axis=1)
    r = np.arange(n_rows)
    inner = np.clip(best, 1, 2 * k - 1)
    fm, f0, fp = cost[r, inner - 1], cost[r, inner], cost[r, inner + 1]
    ok = (best == inner) & (fm - 2 * f0 + fp > 1e-9)
    delta = np.where(ok, np.clip(0.5 * (fm - fp) / np.where(ok, fm - 2 * f0 + fp, 1), -0.5, 0.5), 0)
    want_move = np.zeros((68, 2))
    np.add.at(want_move, rows["point"], (best - k + delta)[:, None] * normals)
    want_weight = np.bincount(rows["point"], 1 / (1 + cost[r, best] / L), 68) / np.bincount(rows["point"], None, 68)

    move, weight = np.empty((68, 2)), np.empty(68)
    center, far = search(gray, points, rot, rows["point"], rows["prev"], rows["next"], len(rows["isolated"]), k,
                         mean, icov, move, weight)
    np.testing.assert_allclose(move, want_move, atol=1e-9)
    np.testing.assert_allclose(weight, want_weight, rtol=1e-9)
    assert center == pytest.approx(np.sqrt(cost[:, k]).mean())
    assert far == pytest.approx(np.mean(np.abs(best - k) > k / 2))
    assert np.count_nonzero(best != k) > n_rows // 2          # the test exercises real moves



def test_compiled_loops_read_float32_and_float64_images_alike(synthetic):
    """The compiled loops take either pixel type (others are read as float32), with one TINY; the two
    types' loops are compiled apart, so they may round a product differently (by an ulp)."""
    from aam.asm import profiles_loops
    from aam.asm.profiles import TINY, bilinear_replicated, sample_strips
    assert profiles_loops.TINY == TINY
    _, test = synthetic
    image, truth = test[0]
    gray = np.round(aam.validation.as_gray(image))            # integer levels: exact in both types
    rows = profile_rows(aam.landmarks.IBUG68_CONTOURS, 68)
    normals = np.tile([0.6, 0.8], (len(rows["point"]), 1))
    at = truth[rows["point"]] + 0.25
    strips = sample_strips(gray.astype(np.float32), at, normals, 5)
    np.testing.assert_allclose(sample_strips(gray.astype(np.float64), at, normals, 5), strips, rtol=1e-14)
    np.testing.assert_array_equal(sample_strips(gray.astype(np.uint8), at, normals, 5), strips)
    one = bilinear_replicated(gray, 10.25, -3.0)
    assert bilinear_replicated(gray.astype(np.float64), 10.25, -3.0) == pytest.approx(one, rel=1e-14)
    L, k = 7, 3
    mean, icov = np.zeros((len(rows["point"]), L)), np.tile(np.eye(L), (len(rows["point"]), 1, 1))
    out = []
    for dtype in (np.float32, np.float64):
        move, weight = np.empty((68, 2)), np.empty(68)
        cost = search(gray.astype(dtype), truth, np.array([1.0, 0.0]), rows["point"], rows["prev"], rows["next"],
                      len(rows["isolated"]), k, mean, icov, move, weight)
        out.append((cost, move, weight))
    np.testing.assert_allclose(out[0][0], out[1][0], rtol=1e-12)
    np.testing.assert_allclose(out[0][1], out[1][1], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[0][2], out[1][2], rtol=1e-12)

# -- (b) search on synthetic faces ----------------------------------------------

def test_search_converges_from_perturbed_boxes(asm, synthetic, starts):
    _, test = synthetic
    before, after = [], []
    for (image, truth), box in zip(test, starts):
        result = asm.fit(image, box=box)
        assert result.method == "asm" and result.points.shape == (68, 2)
        assert len(result.n_iter) == asm.n_levels and len(result.history) == result.n_iterations + 1
        assert result.params["appearance"].size == 0
        before.append(result.initial_error(truth))
        after.append(result.error(truth))
    # measured: start 0.095, fit 0.014 (worst single fit 0.019)
    assert np.max(after) < 0.04
    before, after = np.mean(before), np.mean(after)
    assert after < 0.3 * before
    assert after < 0.025


def test_fit_from_ground_truth_stays(asm, synthetic):
    _, test = synthetic
    errors = [asm.fit(im, initial_shape=gt).error(gt) for im, gt in list(test)[:5]]
    assert np.mean(errors) < 0.02                        # measured 0.0095


def test_shape_coordinates_within_chi_square_bound(asm, synthetic):
    from scipy.stats import chi2

    _, test = synthetic
    K = asm.shape_model.n_modes
    assert asm.shape_bound == pytest.approx(np.sqrt(chi2.ppf(0.99, K)))
    image, truth = test[0]
    # a grotesque start: each point thrown far from the face shape
    rng = np.random.default_rng(7)
    wild = truth + rng.normal(0, 25, truth.shape)
    result = asm.fit(image, initial_shape=wild)
    c = result.params["shape"]
    assert np.sqrt(np.sum(c ** 2)) <= asm.shape_bound + 1e-9
    assert result.mahalanobis == pytest.approx(np.sqrt(np.sum(c ** 2)))
    # and the points are exactly that model instance
    np.testing.assert_allclose(result.points, asm.shape_model.instance(c, result.params["pose"]), atol=1e-8)
    # the clamp itself: a target far outside the model is pulled onto the ball
    d = 500 * asm.shape_model.sigmas[0] * asm.shape_model.modes[0]
    sm = asm.shape_model
    w = np.full(68, 1 / 68)
    c_fit, *_ = fit_shape(sm.mean + d, w, np.zeros(K), sm.mean, sm.pca.components.astype(np.float64), sm.sigmas,
                          1 / sm.sigmas, asm.shape_bound, 3)
    assert np.sqrt(c_fit @ c_fit) == pytest.approx(asm.shape_bound)


def test_criteria_and_box_relation(asm, synthetic):
    _, test = synthetic
    image, truth = test[1]
    box = aam.evaluation.bounding_box(truth)
    start = asm.shape_from_box(box)
    assert normalised_error(start, truth) < 0.06          # the learnt relation places the mean well
    one = asm.fit(image, box=box, criteria=(1, 1, 0.1), keep_history=False)
    assert one.n_iter == [1] * asm.n_levels and one.history == []
    with pytest.raises(ValueError, match="criteria"):
        asm.fit(image, box=box, criteria=(0, 1, 0.1))


def test_start_shapes_move_along_the_first_mode_in_the_same_box(asm, synthetic):
    _, test = synthetic
    box = aam.evaluation.bounding_box(test.shapes[0])
    starts = asm.start_shapes(box, n_starts=5)
    assert len(starts) == len(aam.asm.FIRST_MODE_STARTS) == 5
    np.testing.assert_allclose(starts[0], asm.shape_from_box(box))
    lo, hi = starts[0].min(axis=0), starts[0].max(axis=0)
    for start, value in zip(starts, aam.asm.FIRST_MODE_STARTS):
        c, _ = asm.shape_model.project(start)
        assert c[0] == pytest.approx(value, abs=1e-6)
        np.testing.assert_allclose(c[1:], 0, atol=1e-6)
        s_lo, s_hi = start.min(axis=0), start.max(axis=0)
        np.testing.assert_allclose(s_lo + s_hi, lo + hi, atol=1e-9)            # same centre
        assert np.sum(s_hi - s_lo) == pytest.approx(np.sum(hi - lo))          # same size
    assert len(asm.start_shapes(box)) == 3 and len(asm.start_shapes(box, n_starts=1)) == 1


def test_first_mode_starts_capture_turned_imm_faces():
    """Real data, lean: IMM persons 01-30 train; the 20 turned faces (types 3, 4) of 31-40
    from the shared perturbed boxes. The turn hypotheses must cut the error of one start."""
    folder = shared_path("imm_face_db")
    data = aam.load_dataset(folder)
    train = data.subset(lambda name: int(name[:2]) <= 30)
    turned = data.subset(lambda name: int(name[:2]) > 30 and name[3] in "34")
    boxes = aam.evaluation.read_boxes(shared_path("boxes", "imm_test_perturbed.json"))
    model = ASM.train(train.images, train.shapes, contours=train.contours)
    errors = {}
    for n_starts in (1, 3):
        errors[n_starts] = np.array([normalised_error(model.fit(image, box=boxes[name], n_starts=n_starts,
                                                                keep_history=False).points, truth)
                                     for image, truth, name in zip(turned.images, turned.shapes, turned.names)])
    assert len(turned) == 20
    assert errors[3].mean() < 0.6 * errors[1].mean()        # measured: 0.031 vs 0.087
    assert errors[3].mean() < 0.037
    assert np.mean(errors[3] > 0.05) <= 0.1


# -- (c) files ------------------------------------------------------------------

def test_save_load_round_trip(asm, synthetic, starts, tmp_path):
    _, test = synthetic
    path = tmp_path / "asm.npz"
    asm.save(path)
    back = load_asm(path)
    assert back.kind == "ASM" and back.n_points == 68 and back.contours == asm.contours
    assert repr(back) == repr(asm)
    for (image, _), box in list(zip(test, starts))[:4]:
        np.testing.assert_array_equal(back.fit(image, box=box).points, asm.fit(image, box=box).points)
    with np.load(path, allow_pickle=False) as data:
        assert all(data[k].dtype != object for k in data.files)


def _rewrite(src, dst, change_meta=None, drop=None):
    with np.load(src, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays.pop("__meta__")))
    if change_meta:
        change_meta(meta)
    if drop:
        arrays.pop(drop)
    np.savez(dst, __meta__=np.array(json.dumps(meta)), **arrays)


def test_bad_model_files(asm, tmp_path):
    good = tmp_path / "good.npz"
    asm.save(good)
    raw = good.read_bytes()

    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(aam.ModelFileError, match="truncated.npz"):
        ASM.load(truncated)

    newer = tmp_path / "newer.npz"
    _rewrite(good, newer, change_meta=lambda m: m.update(version=m["version"] + 1))
    with pytest.raises(aam.ModelFileError, match="newer.npz.*version"):
        ASM.load(newer)

    wrong = tmp_path / "wrong.npz"
    write_model_file(wrong, "AAM", {"n_points": 68}, {"x": np.zeros(3)})
    with pytest.raises(aam.ModelFileError, match="wrong.npz.*'AAM'"):
        load_asm(wrong)

    missing = tmp_path / "missing.npz"
    _rewrite(good, missing, drop="level1_profile_icov")
    with pytest.raises(aam.ModelFileError, match="missing.npz"):
        load_asm(missing)

    inconsistent = tmp_path / "inconsistent.npz"
    _rewrite(good, inconsistent, change_meta=lambda m: m.update(profile_length=m["profile_length"] + 2))
    with pytest.raises(aam.ModelFileError, match="inconsistent.npz"):
        load_asm(inconsistent)

    with pytest.raises(aam.ModelFileError, match="nothere.npz"):
        load_asm(tmp_path / "nothere.npz")
    assert zipfile.is_zipfile(good)


# -- (d) input checks -----------------------------------------------------------

def test_dot_sized_starts_end_finite_without_huge_images(asm, synthetic):
    """A start far smaller than the model's face (a dot, a 3-pixel box) is not
    enlarged into a gigantic image (OpenCV failed to allocate terabytes)."""
    _, test = synthetic
    image, truth = test[0]
    hd = np.zeros((1080, 1920), np.uint8)
    for img, kw in [(image, dict(initial_shape=truth * 1e-6 + 100)), (image, dict(box=(10, 10, 3, 3))),
                    (hd, dict(initial_shape=truth * 1e-6 + 500))]:
        result = asm.fit(img, **kw)
        assert np.isfinite(result.points).all()



def test_bad_inputs(asm, synthetic):
    train, test = synthetic
    image, truth = test[0]
    with pytest.raises(aam.ShapeError, match="initial_shape.*68"):
        asm.fit(image, initial_shape=truth[:60])
    with pytest.raises(aam.ShapeError, match="initial_shape: degenerate"):
        asm.fit(image, initial_shape=np.full_like(truth, 40.0))
    bad = truth.copy()
    bad[3, 1] = np.nan
    with pytest.raises(aam.ShapeError, match="initial_shape.*point 3"):
        asm.fit(image, initial_shape=bad)
    with pytest.raises(aam.ImageError, match="image"):
        asm.fit(np.zeros((0, 0), np.uint8), box=(10, 10, 50, 50))
    for box in [(10, 10, 0, 50), (10, 10, 50, -1), (10, 10, np.nan, 5), (1, 2, 3)]:
        with pytest.raises(aam.ShapeError, match="box"):
            asm.fit(image, box=box)
    with pytest.raises(aam.FitError, match="no face detected"):
        asm.fit(np.full((120, 160), 128, np.uint8))
    with pytest.raises(ValueError, match="method"):
        asm.fit(image, box=(10, 10, 50, 50), method="aic")
    with pytest.raises(ValueError, match="n_starts"):
        asm.fit(image, box=(10, 10, 50, 50), n_starts=0)
    with pytest.raises(ValueError, match="n_starts"):
        asm.fit(image, box=(10, 10, 50, 50), n_starts=6)
    holed = aam.validation.as_gray(image)
    holed[int(truth[30, 1]), int(truth[30, 0])] = np.nan       # inside the face: in the pixels read
    with pytest.raises(aam.ImageError, match="NaN"):
        asm.fit(holed, box=aam.evaluation.bounding_box(truth))
    with pytest.raises(aam.ShapeError, match="differ in length"):
        ASM.train(train.images[:3], train.shapes[:2])
    with pytest.raises(aam.ShapeError, match=r"shapes\[1\]"):
        ASM.train(train.images[:2], [train.shapes[0], train.shapes[1][:50]])
    with pytest.raises(aam.ShapeError, match=r"shapes\[0\]"):
        ASM.train(train.images[:2], [bad, train.shapes[1]])
    with pytest.raises(aam.ImageError, match=r"images\[1\]"):
        ASM.train([train.images[0], np.zeros((0, 5))], train.shapes[:2])
    with pytest.raises(ValueError, match="profile_length"):
        ASM.train(train.images[:2], train.shapes[:2], profile_length=4)
    with pytest.raises(aam.AAMError):
        ASM.train(train.images[:2], train.shapes[:2], contours=[((0, 99), False)])
