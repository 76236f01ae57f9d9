"""Fitting on data with exact ground truth: the bundled synthetic faces and
images synthesised by the model itself."""

import cv2
import numpy as np
import pytest

import aam
from aam.evaluation import bounding_box, perturbed_box
from aam.fitting.views import fit_region, level_view
from aam.geometry import fitted_scale


@pytest.fixture(scope="module")
def model(train):
    """The default model: image gradient orientations."""
    return aam.AAM.train(train.images, train.shapes, contours=train.contours)


@pytest.fixture(scope="module")
def intensity_model(train):
    return aam.AAM.train(train.images, train.shapes, contours=train.contours, features="intensity",
                         detector=False)


def fit_errors(model, data, seed=0, **options):
    rng = np.random.default_rng(seed)
    errors, starts = [], []
    for image, truth in data:
        result = model.fit(image, box=perturbed_box(truth, rng), keep_history=False, **options)
        errors.append(result.error(truth))
        starts.append(result.initial_error(truth))
    return np.array(errors), np.array(starts)


@pytest.mark.parametrize("features, method, bound", [
    ("igo", "aic", 0.02), ("igo", "sic", 0.02), ("igo", "poic", 0.05),
    ("intensity", "aic", 0.02), ("intensity", "sic", 0.02), ("intensity", "poic", 0.08)])
def test_fitters_converge_from_perturbed_boxes(model, intensity_model, test_set, features, method, bound):
    m = model if features == "igo" else intensity_model
    errors, starts = fit_errors(m, test_set, method=method)
    assert starts.mean() > 0.08                     # the starts are genuinely off
    assert errors.mean() < bound, errors
    assert errors.mean() < 0.8 * starts.mean()


def test_single_start_without_prior_still_improves(model, test_set):
    errors, starts = fit_errors(model, test_set, method="sic", n_starts=1, prior=False)
    assert np.median(errors) < 0.5 * np.median(starts)


def test_recovers_a_model_instance_exactly(intensity_model):
    """An image the model synthesised is fitted back to its own landmarks."""
    model = intensity_model
    rng = np.random.default_rng(7)
    lv = model.levels[-1]
    c = rng.uniform(-1, 1, model.shape_model.n_modes) * (np.arange(model.shape_model.n_modes) < 4)
    b = np.zeros(lv.texture.n_modes)
    b[:3] = rng.uniform(-1, 1, 3)
    # the same instance whatever sign each mode came out of its PCA with: each coordinate along its mode
    # turned so that the mode's largest value is positive
    for k, modes in ((c, model.shape_model.pca.components), (b, lv.texture.pca.components)):
        k *= np.sign(modes[np.arange(len(modes)), np.abs(modes).argmax(axis=1)])[:len(k)]
    pose = np.array([model.meta["mean_training_scale"], 0.0, 128.0, 128.0])
    background = cv2.GaussianBlur(rng.uniform(0, 255, (256, 256)).astype(np.float32), (0, 0), 4)
    image, truth = model.synthesize(c, b, pose=pose, image=background)
    start = model.shape_model.instance(np.zeros(model.shape_model.n_modes),
                                       pose * [1.06, 0, 1, 1] + [0, 0.03 * pose[0], 4, -3])
    start_err = np.sqrt(np.mean(np.sum((start - truth) ** 2, axis=1)))
    assert start_err > 5
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 0.01)
    for method in ("aic", "sic", "poic"):        # the update rules alone, from the given start
        result = model.fit(image, initial_shape=start, method=method, prior=False, criteria=criteria,
                           regress=False)
        err = np.sqrt(np.mean(np.sum((result.points - truth) ** 2, axis=1)))
        assert err < 1.0, (method, err)      # RMS pixels, from a start 6 px off
    # the start regression takes that start to 1.7 px; aic and sic go on to the truth. (Project-out
    # stops at 1.1 px there: its fixed Jacobian ignores the appearance, and at that point none of its
    # steps lowers the cost.)
    for method in ("aic", "sic"):
        result = model.fit(image, initial_shape=start, method=method, prior=False, criteria=criteria)
        err = np.sqrt(np.mean(np.sum((result.points - truth) ** 2, axis=1)))
        assert result.regressed and err < 1.0, (method, err)


def test_result_records_the_fit(model, test_set):
    image, truth = test_set[0]
    result = model.fit(image, box=bounding_box(truth))
    n = model.n_points
    assert result.points.shape == (n, 2) and result.initial_points.shape == (n, 2)
    assert len(result.n_iter) == len(model.levels)
    assert result.regressed      # the model has a start regression: it moved the start
    assert len(result.history) == 1 + 1 + sum(result.n_iter)
    assert len(result.costs) == sum(result.n_iter)
    np.testing.assert_array_equal(result.history[0], result.initial_points)
    np.testing.assert_allclose(result.history[-1], result.points)
    assert result.status in ("converged", "max_iter") and result.converged == (result.status == "converged")
    assert result.time_ms > 0 and np.isfinite(result.residual) and np.isfinite(result.mahalanobis)
    assert result.params["shape"].shape == (model.shape_model.n_modes,)
    assert result.params["pose"].shape == (4,)
    assert result.error(truth) < 0.03
    facemark = result.as_facemark()
    assert facemark.shape == (1, n, 2) and facemark.dtype == np.float32


def test_residual_and_mahalanobis_flag_a_non_face(model, test_set):
    image, truth = test_set[1]
    good = model.fit(image, box=bounding_box(truth))
    noise = np.random.default_rng(0).uniform(0, 255, image.shape[:2]).astype(np.uint8)
    bad = model.fit(noise, box=bounding_box(truth))
    assert bad.residual > 1.5 * good.residual


def test_criteria(model, test_set):
    image, truth = test_set[2]
    box = bounding_box(truth)
    one = model.fit(image, box=box, criteria=(cv2.TERM_CRITERIA_COUNT, 1, 0), n_starts=1)
    assert one.n_iter == [1] * len(model.levels)
    with pytest.raises(ValueError, match="criteria"):
        model.fit(image, box=box, criteria=(0, 10, 0.1))
    with pytest.raises(ValueError, match="criteria"):
        model.fit(image, box=box, criteria="fast")
    with pytest.raises(ValueError, match="eps"):
        model.fit(image, box=box, criteria=(cv2.TERM_CRITERIA_EPS, 10, 0))


def test_no_nan_escapes(model, test_set):
    image, truth = test_set[3]
    flat = np.full((256, 256), 128, np.uint8)
    for img, box in [(flat, bounding_box(truth)), (image, (0, 0, 3, 3))]:
        for method in ("poic", "aic", "sic"):
            result = model.fit(img, box=box, method=method)
            assert np.isfinite(result.points).all()
            assert np.isfinite(result.costs).all()
        with pytest.raises(aam.FitError, match=r"box \[5000.0, 5000.0, 100.0, 100.0\]: .* 256 x 256 image"):
            model.fit(image, box=(5000, 5000, 100, 100), method=method)     # nothing of it on the image


def test_bad_fit_input(model, test_set):
    image, truth = test_set[0]
    with pytest.raises(ValueError, match="method"):
        model.fit(image, box=bounding_box(truth), method="newton")
    with pytest.raises(ValueError, match="box"):
        model.fit(image, box=(0, 0, -5, 10))
    with pytest.raises(aam.FitError, match="no face detected"):
        model.fit(np.full((120, 160), 128, np.uint8))
    with pytest.raises(aam.ShapeError, match="initial_shape"):
        model.fit(image, initial_shape=truth[:10])
    with pytest.raises(aam.ImageError):
        model.fit(np.zeros((0, 0)), box=bounding_box(truth))
    with pytest.raises(aam.ImageError, match="NaN"):
        model.fit(np.full((64, 64), np.nan, np.float32), box=(0, 0, 30, 30))
    for method in ("aic", "sic", "poic"):                # not a ZeroDivisionError from a compiled loop
        with pytest.raises(aam.ShapeError, match="initial_shape: degenerate"):
            model.fit(image, initial_shape=np.full_like(truth, 50.0), method=method)
        for tiny in (np.zeros((1, 50), np.uint8), np.zeros((40, 1, 3), np.uint8)):   # never read past its edge
            with pytest.raises(aam.ImageError, match="too small"):
                model.fit(tiny, box=(0, 0, 2, 2), method=method)


def test_a_fit_reads_only_the_region_around_its_start(model, test_set):
    """A face in a large frame: the fit converts the part around the start, so a NaN far away is
    never read, one beside the face is; the face is found where it is in the original image."""
    image, truth = test_set[0]
    h, w = image.shape[:2]
    frame = np.zeros((h + 1200, w + 1600, 3), np.float32)
    frame[600:600 + h, 800:800 + w] = image
    frame[-5:, -5:] = np.nan
    box = bounding_box(truth) + np.array([800, 600, 0, 0])
    moved = model.fit(frame, box=box, method="poic", keep_history=False)
    assert np.isfinite(moved.points).all()
    assert aam.evaluation.normalised_error(moved.points - [800, 600], truth) < 0.03
    frame[600 + int(truth[0, 1]), 800 + int(truth[0, 0])] = np.nan
    with pytest.raises(aam.ImageError, match="NaN"):
        model.fit(frame, box=box, method="poic")


@pytest.mark.parametrize("enlarge", [1.0, 3.3, 7.1])
def test_each_level_sees_the_face_at_its_frame_scale(model, test_set, enlarge):
    """Whatever block size the fit's region is averaged over, every level's view holds the face
    at the scale of that level's frame (to the rounding of the reduction's sizes)."""
    image, truth = test_set[0]
    image = cv2.resize(image, None, fx=enlarge, fy=enlarge) if enlarge > 1 else image
    truth = (truth + 0.5) * enlarge - 0.5
    mean = model.shape_model.mean
    region, origin, block = fit_region(image, truth, model.levels[-1].reference_scale, mean)
    assert block == max(1, int(fitted_scale(mean, truth) / model.levels[-1].reference_scale))
    for level in model.levels:
        view, offset, f = level_view(region, truth, level.reference_scale, mean, model.features, origin, block)
        in_view = (truth - offset + 0.5) * f - 0.5
        expected = min(level.reference_scale, fitted_scale(mean, truth))
        assert fitted_scale(mean, in_view) == pytest.approx(expected, rel=0.03)
        assert (in_view.min(axis=0) > 0).all() and (in_view.max(axis=0) < view.shape[1::-1]).all()


@pytest.mark.parametrize("method", ["aic", "poic"])
def test_a_face_several_times_the_frame_size_fits_as_well(model, test_set, method):
    """The same faces enlarged 3.3x: the fit averages its region over 3 x 3 blocks and finishes
    the reduction per level, and lands as well (normalised errors) as on the originals."""
    data = list(test_set)[:8]
    errors, _ = fit_errors(model, data, method=method)
    big = [(cv2.resize(image, None, fx=3.3, fy=3.3, interpolation=cv2.INTER_CUBIC), (truth + 0.5) * 3.3 - 0.5)
           for image, truth in data]
    big_errors, _ = fit_errors(model, big, method=method)
    assert big_errors.mean() < errors.mean() + 0.01, (big_errors, errors)


def test_collapsed_and_collinear_starts_stop_finite(model, test_set):
    image, truth = test_set[1]
    line = np.stack([np.linspace(10, 200, len(truth)), np.full(len(truth), 100.0)], axis=1)
    for start in (line, truth * 1e-6 + 100):
        for method in ("aic", "sic", "poic"):
            result = model.fit(image, initial_shape=start, method=method)
            assert np.isfinite(result.points).all() and np.isfinite(result.residual)
            assert result.status in ("diverged", "max_iter", "converged")
    for method in ("aic", "sic", "poic"):
        with pytest.raises(aam.FitError, match="initial_shape: the start lies outside"):
            model.fit(image, initial_shape=truth * 1e6, method=method)        # off the image


def test_facemark_adapter(model, test_set):
    image, truth = test_set[4]
    facemark = aam.createFacemarkAAM(model, box_kind="landmarks")
    ok, landmarks = facemark.fit(image, np.array([bounding_box(truth)]))
    assert ok and len(landmarks) == 1
    assert landmarks[0].shape == (1, model.n_points, 2) and landmarks[0].dtype == np.float32
    assert aam.evaluation.normalised_error(landmarks[0][0], truth) < 0.03
    ok, landmarks = facemark.fit(image, np.zeros((0, 4)))
    assert not ok and landmarks == []


def test_saved_model_fits_identically(model, test_set, tmp_path):
    model.save(tmp_path / "m.npz")
    loaded = aam.load_model(tmp_path / "m.npz")
    image, truth = test_set[5]
    a = model.fit(image, box=bounding_box(truth))
    b = loaded.fit(image, box=bounding_box(truth))
    np.testing.assert_array_equal(a.points, b.points)


def test_convergence_experiment(model, test_set):
    from aam.evaluation import convergence_experiment

    images, shapes = test_set.images[:4], test_set.shapes[:4]
    result = convergence_experiment(model, images, shapes, [0.0, 0.4], {"one": {"n_starts": 1}},
                                    thresholds=(0.02, 0.05), seed=1)
    assert result["magnitudes"] == [0.0, 0.4] and set(result["converged"]) == {0.02, 0.05}
    near, far = result["converged"][0.05]["one"]
    assert near == 1.0 and far < near                      # a start 40% of a face off is out of reach
    assert len(result["errors"]["one"][0]) == 4


@pytest.mark.parametrize("method", ["aic", "poic"])
def test_finalists_keep_the_least_residual(model, test_set, method):
    # the best coarse hypothesis is among the finalists (pruned on the finest level by residual after a few
    # iterations, so not bound to be better, but here never worse by more than 1e-4 of the residual: the
    # models of the PCA through the Gram matrix gave 0.4726170 against 0.4726044 on one image)
    for image, truth in list(test_set)[:4]:
        box = perturbed_box(truth, np.random.default_rng(3), 0.15, 0.08)
        one = model.fit(image, box=box, method=method, n_starts=5, n_finalists=1, start_scales=1.0,
                        keep_history=False)
        three = model.fit(image, box=box, method=method, n_starts=5, n_finalists=3, start_scales=1.0,
                          keep_history=False)
        assert three.residual <= one.residual * (1 + 1e-4)
    assert model.fit(image, box=box, n_finalists=1).points.tolist() == model.fit(image, box=box).points.tolist()
    with pytest.raises(aam.ParameterError, match="n_finalists"):
        model.fit(image, box=box, n_finalists=0)
    with pytest.raises(aam.ParameterTypeError, match="n_finalists"):
        model.fit(image, box=box, n_finalists="3")


def test_start_scales_search_each_scale_and_keep_the_least_residual(model, test_set):
    # a box 70% too large: the box alone loses some faces; the search from its smaller scales finds them all;
    # the box default (aic: the box 15% smaller and 15% larger) is such a search
    from aam.fitting.fitter import BOX_START_SCALES
    errors = {"one": [], "scales": []}
    for image, truth in list(test_set)[:8]:
        x, y, w, h = bounding_box(truth)
        box = (x - 0.35 * w, y - 0.35 * h, 1.7 * w, 1.7 * h)
        one = model.fit(image, box=box, start_scales=1.0, n_finalists=1, keep_history=False)
        scales = model.fit(image, box=box, start_scales=(1.0, 0.75, 0.6), keep_history=False)
        errors["one"].append(one.error(truth))
        errors["scales"].append(scales.error(truth))
    assert max(errors["one"]) > 0.05 and max(errors["scales"]) < 0.03
    assert model.fit(image, box=box, start_scales=BOX_START_SCALES["aic"]).points.tolist() == \
        model.fit(image, box=box).points.tolist()
    # from landmarks, one start; the history begins at the start, then the regressed start
    start = model.fit(image, initial_shape=truth, keep_history=True)
    assert start.points.tolist() == model.fit(image, initial_shape=truth, start_scales=1.0).points.tolist()
    assert np.array_equal(scales.initial_points, model.shape_from_box(box))
    for bad, kind in [(0.2, aam.ParameterError), ((1.0, 3.0), aam.ParameterError), ("1", aam.ParameterTypeError),
                      ((), aam.ParameterError)]:
        with pytest.raises(kind, match="start_scales"):
            model.fit(image, box=box, start_scales=bad)


def test_search_starts_keeps_the_best_of_each_scale(model, test_set):
    from aam.fitting.fitter import search_starts
    image, truth = test_set[0]
    fitter = model.fitter(method="aic")
    gray, origin, block = fit_region(image, model.shape_from_box(bounding_box(truth)), fitter.reference_scales[-1],
                                     model.shape_model.mean)
    algo = fitter.algorithms[0]
    feat, offset, f = level_view(gray, truth, fitter.reference_scales[0], algo.d.mean, model.features, origin, block)
    start = (truth - offset + 0.5) * f - 0.5
    hyp = search_starts(algo, feat, start, None, (1.0, 0.8, 1.2), 5, 2, 30, 0.2)
    assert sorted(hyp.labels.tolist()) == [0, 0, 1, 1, 2, 2]       # two of each scale's five
    res, _ = hyp.residuals()
    assert np.all(np.diff(res) >= 0)                                 # best first


def test_prior_weight_pulls_towards_the_mean_and_comes_from_the_model(model, test_set, tmp_path):
    from aam.fitting.fitter import DEFAULT_PRIOR_WEIGHT
    # a heavier shape prior: every fit nearer the mean shape (in sigma units); the model's own weight per method
    # (meta fit_defaults) is the default, an explicit one wins, a bad one is a named error
    image, truth = test_set[2]
    box = bounding_box(truth)
    for method in ("aic", "poic"):
        free, weighted = (model.fit(image, box=box, method=method, prior_weight=w, keep_history=False)
                          for w in (1.0, 1e4))
        assert weighted.mahalanobis < 0.5 * free.mahalanobis
        assert model.fit(image, box=box, method=method, prior_weight=DEFAULT_PRIOR_WEIGHT).points.tolist() == \
            model.fit(image, box=box, method=method).points.tolist()
    model.save(tmp_path / "own.npz")
    own = aam.load_model(tmp_path / "own.npz")
    own.meta["fit_defaults"] = {"prior_weight": {"aic": 1e4}}
    assert own.fitter().settings.prior_weight == 1e4
    assert own.fitter(method="poic").settings.prior_weight == DEFAULT_PRIOR_WEIGHT
    assert own.fit(image, box=box).points.tolist() == model.fit(image, box=box, prior_weight=1e4).points.tolist()
    assert own.fit(image, box=box, prior_weight=DEFAULT_PRIOR_WEIGHT).points.tolist() == \
        model.fit(image, box=box).points.tolist()
    for bad, kind in [(-1, aam.ParameterError), (float("nan"), aam.ParameterError), ("12", aam.ParameterTypeError),
                      (True, aam.ParameterTypeError)]:
        with pytest.raises(kind, match="prior_weight"):
            model.fit(image, box=box, prior_weight=bad)
