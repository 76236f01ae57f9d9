"""Issue 18 for the models, fitters, warps, features, detection, tracking and the Facemark adapter:
every bad parameter a named error (a bad type ParameterTypeError, a bad value ParameterError), sizes
past the limits refused before anything is allocated, broken model files refused when loaded,
degenerate training data refused, and fits from starts off the image refused (or, when a fit ends
off it, reported as diverged)."""

import copy
import math

import cv2
import numpy as np
import pytest

import aam
from aam.errors import (FitError, ImageError, ModelFileError, ParameterError, ParameterIndexError,
                        ParameterTypeError, ShapeError)
from aam.evaluation import bounding_box
from aam.fitting import parse_criteria
from aam.geometry import apply_similarity
from aam.model_file import read_model_file
from aam.pca import PCA
from aam.tracking import LandmarkSmoother, OneEuroFilter, Tracker, calibrate_tracking
from aam.validation import (as_bool, as_count, as_fraction, as_image_size, as_index, as_number, check_on_image,
                            per_level_counts)

COUNT_EPS = cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS


@pytest.fixture(scope="module")
def small(train):
    return train.images[:15], train.shapes[:15]


@pytest.fixture(scope="module")
def model(small):
    return aam.AAM.train(*small, detector=False, start_regression={"n_samples": 2})


@pytest.fixture(scope="module")
def asm(small):
    return aam.ASM.train(*small)


@pytest.fixture(scope="module")
def files(model, asm, tmp_path_factory):
    folder = tmp_path_factory.mktemp("models")
    out = {}
    for m in (model, asm):
        path = str(folder / f"{m.kind}.npz")
        m.save(path)
        out[m.kind] = (path, read_model_file(path))
    return out


def loaded(files, kind, change):
    """The model file's content changed by `change(meta, arrays)`, as its class loads it."""
    path, (meta, arrays) = files[kind]
    meta, arrays = copy.deepcopy(meta), {k: v.copy() for k, v in arrays.items()}
    change(meta, arrays)
    return (aam.AAM if kind == "AAM" else aam.ASM).from_model_file(path, meta, arrays)


def with_nan(a):
    a = np.array(a, dtype=np.float64)
    a.flat[0] = np.nan
    return a


# -- the shared checks ------------------------------------------------------------------------

def test_counts_booleans_numbers_and_indices():
    assert as_count(3, "n") == 3 and as_count(np.int64(3), "n") == 3 and as_count(3.0, "n") == 3
    for bad in ("3", True, np.True_, None, [3]):
        with pytest.raises(ParameterTypeError, match="n: expected an integer"):
            as_count(bad, "n")
    for bad in (2.5, float("nan"), float("inf")):
        with pytest.raises(ParameterError, match="n: expected an integer"):
            as_count(bad, "n")
    with pytest.raises(ParameterError, match=r"n: must be at most 10 \(LIMIT\)"):
        as_count(11, "n", maximum=10, limit="LIMIT")
    assert as_bool(np.False_, "b") is False
    for bad in ("no", 0, 1, None, np.array([True, False])):
        with pytest.raises(ParameterTypeError, match="b: expected True or False"):
            as_bool(bad, "b")
    assert as_number(np.float32(0.5), "x", 0, 1) == 0.5
    with pytest.raises(ParameterTypeError):
        as_number(True, "x")
    for bad in (float("nan"), float("inf"), -1.0):
        with pytest.raises(ParameterError):
            as_number(bad, "x", 0.0)
    assert as_number(float("inf"), "x", 0.0, infinite=True) == float("inf")
    with pytest.raises(ParameterError, match=r"\(0, 1\]"):
        as_fraction(0, "f")
    assert as_index(-1, 3, "level") == 2
    with pytest.raises(ParameterIndexError, match="level: index 3 out of range"):
        as_index(3, 3, "level")
    with pytest.raises(ParameterTypeError):
        as_index("0", 3, "level")


def test_per_level_counts_and_image_sizes():
    assert per_level_counts(np.int64(4), 2, cap=3) == [3, 3]
    for bad in ("3", [[1, 2]], {"a": 1}):
        with pytest.raises(ParameterTypeError):
            per_level_counts(bad, 2)
    with pytest.raises(ParameterError, match="one value per level"):
        per_level_counts([1, 2, 3], 2)
    assert as_image_size((640.0, 480)) == (640, 480)
    with pytest.raises(ParameterError, match="MAX_IMAGE_PIXELS"):
        as_image_size((10 ** 6, 10 ** 6))
    for bad in ("big", 5, (1, 2, 3)):
        with pytest.raises(ParameterTypeError):
            as_image_size(bad)


def test_criteria():
    assert parse_criteria((COUNT_EPS, 30, 0.2)) == (30, 0.2)
    assert parse_criteria([cv2.TERM_CRITERIA_COUNT, 5, "unused"]) == (5, 0.0)      # eps not read without EPS
    with pytest.raises(ParameterError, match="MAX_ITERATIONS"):
        parse_criteria((COUNT_EPS, 10 ** 9, 0.1))
    for bad in ((COUNT_EPS, "30", 0.2), ("count", 30, 0.2), "fast", (3, 30), {"type": 3}):
        with pytest.raises(ParameterTypeError):
            parse_criteria(bad)
    for bad in ((COUNT_EPS, 2.5, 0.2), (COUNT_EPS, 30, float("nan")), (COUNT_EPS, 30, 0), (4, 30, 0.2)):
        with pytest.raises(ParameterError):
            parse_criteria(bad)


# -- 3. options of the wrong type or value -------------------------------------------------------

@pytest.mark.parametrize("options, error, match", [
    ({"method": ["aic"]}, ParameterTypeError, "method"),
    ({"method": "AIC"}, ParameterError, "method: unknown 'AIC'"),
    ({"prior": np.array([1, 2])}, ParameterTypeError, "prior"),
    ({"prior": "no"}, ParameterTypeError, "prior: expected True or False"),
    ({"prior": None}, ParameterTypeError, "prior"),
    ({"n_starts": "3"}, ParameterTypeError, "n_starts"),
    ({"n_starts": 2.5}, ParameterError, "n_starts"),
    ({"n_starts": True}, ParameterTypeError, "n_starts"),
    ({"n_starts": 10 ** 6}, ParameterError, "MAX_STARTS"),
    ({"regress": "yes"}, ParameterTypeError, "regress"),
    ({"keep_history": None}, ParameterTypeError, "keep_history"),
    ({"n_shape": -1}, ParameterError, "n_shape"),
    ({"n_shape": [1, 2, 3]}, ParameterError, "one value per level"),
    ({"n_appearance": [[1, 2]]}, ParameterTypeError, "n_appearance"),
    ({"criteria": (COUNT_EPS, 10 ** 9, 0.1)}, ParameterError, "MAX_ITERATIONS"),
])
def test_fit_options(model, train, options, error, match):
    image, truth = train[0]
    with pytest.raises(error, match=match):
        model.fit(image, box=bounding_box(truth), **options)


def test_a_cached_fitter_does_not_let_a_wrong_type_through(model, train):
    """``AAM.fitter`` answers a repeated request without checks: 1 == True must not pass for a bool."""
    image, truth = train[0]
    model.fit(image, box=bounding_box(truth), prior=True, n_shape=1)
    with pytest.raises(ParameterTypeError, match="prior"):
        model.fit(image, box=bounding_box(truth), prior=1)
    with pytest.raises(ParameterTypeError, match="n_shape"):
        model.fit(image, box=bounding_box(truth), n_shape=True)
    ok = model.fit(image, box=bounding_box(truth), prior=np.True_, n_starts=np.int64(3))
    assert ok.points.shape == (68, 2)


def test_fitter_levels_and_models(model):
    with pytest.raises(ParameterIndexError):
        model.fitter(levels=5)
    with pytest.raises(ParameterTypeError):
        model.fitter(levels="0")
    with pytest.raises(ParameterError, match="increasing"):
        model.fitter(levels=[1, 0])
    with pytest.raises(ParameterTypeError, match="model"):
        aam.fitting.Fitter("aam")
    assert model.fitter(levels=-1).settings.levels == (1,)


def test_synthesize_sample_project(model, train):
    image, truth = train[0]
    with pytest.raises(ParameterIndexError, match="level: index 99"):
        model.synthesize(level=99)
    with pytest.raises(ParameterTypeError, match="level"):
        model.synthesize(level="0")
    with pytest.raises(ParameterError, match="level"):
        model.synthesize(level=1.5)
    with pytest.raises(ParameterTypeError, match="coordinates"):
        model.synthesize(c=["a"])
    with pytest.raises(ShapeError, match="modes"):
        model.synthesize(c=np.ones(500))
    with pytest.raises(ParameterError, match="pose"):
        model.synthesize(pose=(1, 2, 3))
    with pytest.raises(ParameterError, match="MAX_IMAGE_PIXELS"):
        model.synthesize(image_size=(10 ** 6, 10 ** 6))
    with pytest.raises(ParameterError, match="MAX_IMAGE_PIXELS"):           # the size the pose implies
        model.synthesize(pose=(100.0, 0.0, 1e7, 1e7))
    with pytest.raises(ParameterError, match="image_size"):
        model.synthesize(image_size=(-5, 10))
    picture, points = model.synthesize(level=-2, image_size=(64, 48))
    assert picture.shape[:2] == (48, 64)              # (IGO textures render as their 2 channels)
    with pytest.raises(ParameterIndexError):
        model.sample(image, truth, level=5)
    with pytest.raises(ImageError):
        model.project(None, truth)
    with pytest.raises(ParameterError, match="image_size"):
        model.default_pose((0, 0))


def test_shape_from_box(model, asm):
    box = (50, 50, 100, 100)
    for m in (model, asm):
        with pytest.raises(ParameterError, match="kind: unknown 'face'"):
            m.shape_from_box(box, kind="face")
        with pytest.raises(ParameterTypeError, match="kind"):
            m.shape_from_box(box, kind=["landmarks"])
        with pytest.raises(ParameterError, match="no 'detector' box relation"):
            m.shape_from_box(box, kind="detector")
        with pytest.raises(ShapeError, match="box"):
            m.shape_from_box("abc")


@pytest.mark.parametrize("options, error, match", [
    ({"n_shape_modes": -1}, ParameterError, "n_shape_modes"),
    ({"n_shape_modes": "3"}, ParameterTypeError, "n_shape_modes"),
    ({"scales": (float("nan"), 1.0)}, ParameterError, "scales"),
    ({"scales": (0.5, 2.0)}, ParameterError, "scales"),
    ({"scales": "ab"}, ParameterTypeError, "scales"),
    ({"scales": (0.5, 0.5, 1.0)}, ParameterError, "distinct"),
    ({"scales": np.linspace(0.2, 1, 20)}, ParameterError, "MAX_LEVELS"),
    ({"frame_pixels": -100}, ParameterError, "frame_pixels"),
    ({"frame_pixels": 10 ** 9}, ParameterError, "MAX_FRAME_PIXELS"),
    ({"frame_pixels": 3}, ParameterError, "coarsest level"),
    ({"frame_pixels": "big"}, ParameterTypeError, "frame_pixels"),
    ({"shape_variance": 1.5}, ParameterError, "shape_variance"),
    ({"texture_variance": "x"}, ParameterTypeError, "texture_variance"),
    ({"max_texture_modes": -3}, ParameterError, "max_texture_modes"),
    ({"triangles": [[0, 1, 500]]}, ShapeError, r"triangles: vertex indices must lie in \[0, 68\), got 500"),
    ({"triangles": np.array([[0.5, 1, 2]])}, ParameterTypeError, "triangles"),
    ({"contours": [([0, 1, 500], False)]}, ShapeError, "contours"),
    ({"features": ["igo"]}, ParameterTypeError, "features"),
    ({"detector": "no"}, ParameterTypeError, "detector"),
    ({"progress": 1}, ParameterTypeError, "progress"),
    ({"start_regression": "yes"}, ParameterTypeError, "start_regression"),
    ({"start_regression": {"n_samples": 10 ** 6}}, ParameterError, "MAX_SAMPLES"),
    ({"start_regression": {"n_stages": 10 ** 6}}, ParameterError, "MAX_STAGES"),
    ({"start_regression": {"seed": "x"}}, ParameterTypeError, "seed"),
    ({"start_regression": {"ridge": True}}, ParameterTypeError, "ridge"),
    ({"start_regression": {"perturbation": float("nan")}}, ParameterError, "perturbation"),
])
def test_aam_training_options(small, options, error, match):
    options = {"detector": False, "start_regression": {"n_samples": 2}, **options}
    with pytest.raises(error, match=match):
        aam.AAM.train(*small, **options)


@pytest.mark.parametrize("options, error, match", [
    ({"levels": 100}, ParameterError, "MAX_LEVELS"),
    ({"levels": "4"}, ParameterTypeError, "levels"),
    ({"profile_length": 4}, ParameterError, "odd"),
    ({"profile_length": 10 ** 6 + 1}, ParameterError, "MAX_PROFILE_LENGTH"),
    ({"search_length": 10 ** 6}, ParameterError, "MAX_SEARCH_LENGTH"),
    ({"regularisation": float("inf")}, ParameterError, "regularisation"),
    ({"shape_quantile": "x"}, ParameterTypeError, "shape_quantile"),
    ({"noise": -1.0}, ParameterError, "noise"),
    ({"face_size": float("nan")}, ParameterError, "face_size"),
])
def test_asm_training_options(small, options, error, match):
    with pytest.raises(error, match=match):
        aam.ASM.train(*small, **options)


def test_asm_fit_options(asm, train):
    image, truth = train[0]
    box = bounding_box(truth)
    for options, error in [({"n_starts": 10}, ParameterError), ({"n_starts": "2"}, ParameterTypeError),
                           ({"method": ["asm"]}, ParameterTypeError), ({"keep_history": "no"}, ParameterTypeError),
                           ({"criteria": (COUNT_EPS, 10 ** 9, 0.1)}, ParameterError)]:
        with pytest.raises(error):
            asm.fit(image, box=box, **options)
    with pytest.raises(ParameterTypeError, match="regress"):
        asm.fitter().fit(image, box=box, regress="no")
    asm.fit(image, box=box, n_shape=1)
    with pytest.raises(ParameterTypeError, match="n_shape"):
        asm.fit(image, box=box, n_shape=True)
    with pytest.raises(ParameterError, match="n_starts"):
        asm.start_shapes(box, 100)
    assert asm.fit(image, box=box, n_starts=np.int64(2)).points.shape == (68, 2)


def test_tracker_options(model, train):
    for options, error in [({"method": ["poic"]}, ParameterTypeError), ({"motion": "fast"}, ParameterTypeError),
                           ({"motion": float("nan")}, ParameterError), ({"reacquire_starts": 10 ** 6}, ParameterError),
                           ({"redetect_every": 2.5}, ParameterError), ({"box_kind": "x"}, ParameterError),
                           ({"fps": -1}, ParameterError), ({"max_candidates": "x"}, ParameterTypeError),
                           ({"thresholds": {"residual": float("nan"), "mahalanobis": 3.0}}, ParameterError),
                           ({"smoothing": {"freq": "x"}}, ParameterTypeError), ({"n_shape": "x"}, ParameterTypeError),
                           ({"criteria": (COUNT_EPS, 10 ** 9, 0.1)}, ParameterError)]:
        with pytest.raises(error):
            Tracker(model, **{"box_kind": "landmarks", **options})
    with pytest.raises(ParameterError, match="detector"):
        Tracker(model, detector=lambda frame: np.zeros((2, 3))).update(train.images[0])
    with pytest.raises(ParameterError, match="detector"):
        Tracker(model, detector=lambda frame: "garbage").update(train.images[0])
    tracker = Tracker(model, box_kind="landmarks", thresholds={"residual": float("inf"), "mahalanobis": 3.0})
    assert tracker.thresholds["residual"] == float("inf")


def test_a_broken_stored_calibration_is_named(model):
    config = Tracker(model, box_kind="landmarks").config()
    model.meta["tracking"] = {"calibrations": [{"config": config}]}
    try:
        with pytest.raises(ParameterError, match="calibration 0: no 'residual'"):
            Tracker(model, box_kind="landmarks")
    finally:
        model.meta.pop("tracking")


def test_calibration_options(model, small):
    images, shapes = small[0][:4], small[1][:4]
    for options, error in [({"n_images": "x"}, ParameterTypeError), ({"quantile": 200}, ParameterError),
                           ({"margin": "x"}, ParameterTypeError), ({"store": "yes"}, ParameterTypeError),
                           ({"bogus": 1}, ParameterError), ({"tracker": "x"}, ParameterTypeError)]:
        with pytest.raises(error):
            calibrate_tracking(model, images, shapes, **options)
    with pytest.raises(ParameterError, match="lengths"):
        calibrate_tracking(model, images, shapes[:3])


def test_smoothing_options(train):
    for options in ({"freq": True}, {"freq": "x"}, {"beta": "x"}):
        with pytest.raises(ParameterTypeError):
            OneEuroFilter(**options)
    for options in ({"freq": float("inf")}, {"beta": -1}, {"d_cutoff": 0}):
        with pytest.raises(ParameterError):
            OneEuroFilter(**options)
    f = OneEuroFilter()
    f(np.zeros((3, 2)))
    with pytest.raises(ShapeError, match="reset"):
        f(np.ones((4, 2)))
    with pytest.raises(ParameterTypeError, match="gap"):
        f(np.ones((3, 2)), gap="x")
    s = LandmarkSmoother()
    s(train.shapes[0])
    with pytest.raises(ShapeError, match="68"):
        s(train.shapes[0][:10])
    with pytest.raises(ParameterError, match="gap"):
        s(train.shapes[0], gap=0.5)


def test_detection_facemark_features_geometry(model, train):
    image, truth = train[0]
    for options, error in [({"scale_factor": 1.0}, ParameterError), ({"scale_factor": "x"}, ParameterTypeError),
                           ({"min_neighbors": -1}, ParameterError), ({"min_size": (-1, 5)}, ParameterError),
                           ({"cascade": "../../../etc/passwd"}, ParameterError), ({"cascade": 5}, ParameterTypeError)]:
        with pytest.raises(error):
            aam.detect_faces(image, detector="haar", **options)
    for options, error in [({"detector": "dlib"}, ParameterError), ({"detector": ["haar"]}, ParameterTypeError),
                           ({"min_score": 1.5}, ParameterError), ({"min_score": float("nan")}, ParameterError),
                           ({"min_score": "0.5"}, ParameterTypeError)]:
        with pytest.raises(error, match=next(iter(options))):
            aam.detect_faces(image, **options)
    with pytest.raises(ShapeError):
        aam.detection.best_match([[0, 0, 0, 0]], [0, 0, 10, 10])
    with pytest.raises(ParameterError, match="box_kind"):
        aam.createFacemarkAAM(model, box_kind="x")
    for option in ("keep_history", "bogus", "initial_shape"):
        with pytest.raises(ParameterError, match="fit_options"):
            aam.createFacemarkAAM(model, **{option: 1})
    with pytest.raises(ParameterTypeError):
        aam.features.compute_features(image[:, :, 0].astype(np.float32), None)
    with pytest.raises(ParameterError):
        aam.features.downscale(np.zeros((8, 8), np.float32), 0)
    with pytest.raises(ParameterError):
        aam.geometry.similarity_matrix([1, 2, 3])
    with pytest.raises(ParameterError):
        apply_similarity(truth, [1, 2, 3])
    with pytest.raises(ShapeError):
        aam.geometry.invert_similarity([np.nan, 0, 0, 0])
    with pytest.raises(ParameterTypeError, match="weights"):
        aam.procrustes.align(truth, train.shapes[1], weights="x")
    with pytest.raises(ParameterError, match="MAX_ITERATIONS"):
        model.shape_model.project(truth, n_iter=10 ** 9)
    with pytest.raises(ParameterError, match="pose"):
        model.shape_model.instance(pose=(1, 2))


def test_warp_parameters_and_sizes(train):
    shape = train.shapes[0]
    with pytest.raises(ParameterError, match="MAX_FRAME_PIXELS"):      # refused before a frame is made
        aam.PiecewiseAffineWarp(shape, None, (200000, 200000))
    with pytest.raises(ParameterTypeError, match="frame_size"):
        aam.PiecewiseAffineWarp(shape, None, ("a", "b"))
    with pytest.raises(ParameterError, match="MAX_FRAME_PIXELS"):
        aam.PiecewiseAffineWarp.from_shape(shape, n_pixels=1e12)
    with pytest.raises(ParameterError, match="scale"):
        aam.PiecewiseAffineWarp.from_shape(shape, scale=float("inf"))
    warp = aam.PiecewiseAffineWarp.from_shape(shape, n_pixels=800)
    with pytest.raises(ParameterError, match="MAX_IMAGE_PIXELS"):
        warp.render(np.zeros(warp.n_pixels), shape, image_size=(10 ** 6, 10 ** 6))
    with pytest.raises(ParameterError, match="MAX_IMAGE_PIXELS"):
        warp.render(np.zeros(warp.n_pixels), shape * 1e5)
    with pytest.raises(ParameterError, match="interpolation"):
        warp.sample(np.zeros((64, 64), np.float32), shape, interpolation="x")
    with pytest.raises(ImageError):
        warp.sample(np.zeros((64, 64), bool), shape)
    with pytest.raises(ShapeError, match="texture"):
        warp.gradient(np.zeros(7))


# -- 4. model files that load but are broken ------------------------------------------------------

def set_meta(keys, value):
    def change(meta, arrays):
        target = meta
        for k in keys[:-1]:
            target = target[k]
        target[keys[-1]] = value
    return change


def set_array(key, value):
    def change(meta, arrays):
        arrays[key] = value(arrays[key]) if callable(value) else value
    return change


@pytest.mark.parametrize("change, match", [
    (set_array("shape_mean", with_nan), "shape: mean or modes not finite"),
    (set_array("level1_texture_mean", with_nan), "level 1: level1_texture: mean or modes not finite"),
    (set_array("shape_variances", np.zeros_like), "shape: variances must be positive"),
    (set_array("shape_components", lambda a: 3 * a), "not orthonormal"),
    (set_meta(["contours"], [[[0, 1, 68], False]]), "contours.*68 is out of range"),
    (set_meta(["training", "box_init", "landmarks"], [1.0, 0.0]), r"box_init\['landmarks'\]"),
    (set_meta(["training", "box_init", "landmarks"], [0.0, 0.0, 0.0]), r"box_init\['landmarks'\]"),
    (set_meta(["training", "box_init", "detector"], "x"), r"box_init\['detector'\]"),
    (set_array("level0_reference_pose", np.zeros(4)), "level 0: reference_pose: of zero scale"),
    (set_array("triangles", lambda t: t + 100), "triangles: vertex indices"),
    (set_array("triangles", lambda t: t + 0.5), "triangles"),
    (set_array("level0_texture_components", lambda a: a[:, :-3]), "level0_texture: modes of shape"),
    (set_array("level1_appearance_shape_sigmas", lambda a: a[:-1]), "level 1: appearance model"),
    (set_array("level1_reference_shape", lambda a: a[:-1]), "level 1: reference_shape: expected 68 points"),
    (lambda meta, arrays: meta["levels"][1].__setitem__("frame_size", [200000, 200000]), "MAX_FRAME_PIXELS"),
    (lambda meta, arrays: meta["levels"][1].__setitem__("scale", 0.5), "increasing"),
    (lambda meta, arrays: meta.__setitem__("levels", meta["levels"] * 50), "MAX_LEVELS"),
    (set_meta(["training", "mean_training_scale"], float("nan")), "mean_training_scale"),
    (set_meta(["start_regression", "n_stages"], 10 ** 9), "MAX_STAGES"),
    (set_meta(["training", "tracking"], {"calibrations": [{"config": {}, "residual": "x"}]}), "calibration 0"),
])
def test_broken_aam_files(files, change, match):
    with pytest.raises(ModelFileError, match=match) as info:
        loaded(files, "AAM", change)
    assert str(info.value).startswith(files["AAM"][0])           # naming the file


@pytest.mark.parametrize("change, match", [
    (set_array("shape_mean", with_nan), "not finite"),
    (set_array("shape_variances", np.zeros_like), "variances must be positive"),
    (set_meta(["contours"], [[[0, 1, 68], False]]), "out of range"),
    (set_meta(["n_levels"], 100), "MAX_LEVELS"),
    (set_meta(["reference_scale"], float("inf")), "reference_scale"),
    (set_meta(["training", "shape_quantile"], 2.0), "shape_quantile"),
    (set_meta(["training", "noise"], "x"), "noise"),
    (set_meta(["training", "n_shape"], "x"), "n_shape"),
    (set_meta(["search_length"], 10 ** 9), "MAX_SEARCH_LENGTH"),
    (set_meta(["training", "box_init"], {}), "box relation"),
])
def test_broken_asm_files(files, change, match):
    with pytest.raises(ModelFileError, match=match) as info:
        loaded(files, "ASM", change)
    assert str(info.value).startswith(files["ASM"][0])


def test_intact_files_load_and_fit_as_the_models(files, model, asm, train):
    image, truth = train[1]
    for m in (model, asm):
        again = loaded(files, m.kind, lambda meta, arrays: None)
        a, b = m.fit(image, box=bounding_box(truth)), again.fit(image, box=bounding_box(truth))
        np.testing.assert_array_equal(a.points, b.points)


# -- 5. degenerate training data ----------------------------------------------------------------

def pose_only(shape, n=15):
    centre = shape.mean(axis=0)
    out = []
    for k in range(n):
        s, t = 0.8 + 0.02 * k, 0.05 * k
        out.append(apply_similarity(shape - centre, (s * math.cos(t), s * math.sin(t), 0.0, 0.0)) + centre + [k, -k])
    return out


def test_shapes_that_do_not_vary_are_refused(small):
    images, shapes = small
    for degenerate in ([shapes[0].copy() for _ in shapes], pose_only(shapes[0])):
        with pytest.raises(ShapeError, match="no variation to model"):
            aam.ShapeModel.train(degenerate)
        with pytest.raises(ShapeError, match="shapes .*no variation"):
            aam.AAM.train(images, degenerate, detector=False, start_regression=False)
        with pytest.raises(ShapeError, match="shapes .*no variation"):
            aam.ASM.train(images, degenerate)


def test_textures_and_parameters_that_do_not_vary_are_refused():
    with pytest.raises(ShapeError, match="textures .*no variation"):
        aam.TextureModel.train(np.ones((10, 50)))
    with pytest.raises(ShapeError, match="no variation"):
        PCA.fit(np.ones((10, 5)) + 1e-17 * np.arange(50).reshape(10, 5))
    with pytest.raises(ShapeError, match="appearance parameters: no variation"):
        aam.AppearanceModel.train(np.zeros((10, 2)), np.zeros((10, 3)), [1.0, 1.0], [1.0, 1.0, 1.0])
    rng = np.random.default_rng(0)
    with pytest.raises(ParameterError, match="n_modes"):
        PCA.fit(rng.normal(size=(10, 5)), n_modes=-1)
    little = PCA.fit(rng.normal(size=(10, 5)) * 1e-6)            # small but real variation is modelled
    assert little.n_modes >= 1


# -- 6. fits that cannot be right ------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["AAM", "ASM"])
def test_starts_off_the_image_are_refused(model, asm, train, kind):
    m = model if kind == "AAM" else asm
    image, truth = train[0]
    with pytest.raises(FitError, match=r"box \[10000.0, 10000.0, 100.0, 100.0\]: .* 256 x 256 image"):
        m.fit(image, box=(10000, 10000, 100, 100))
    with pytest.raises(FitError, match="initial_shape: the start lies outside the 256 x 256 image"):
        m.fit(image, initial_shape=truth + [1e6, 0])
    with pytest.raises(FitError, match="box"):
        m.fit(image, box=(-5e5, -5e5, 1e6, 1e6))                 # a box around the image, of no face in it
    half = m.fit(image, box=(-60.0, 60.0, 130.0, 130.0))        # half of it on the image: a fit
    assert np.isfinite(half.points).all()
    dot = m.fit(image, box=(100, 100, 1e-3, 1e-3))               # a start of no size: a fit that says so
    assert dot.status == "diverged" and not dot.converged


def test_check_on_image():
    points = np.array([[-5.0, 0], [-5, 1], [-5, 2], [1, 1]])
    check_on_image(points, (10, 10))                             # one of four
    with pytest.raises(FitError, match="initial_shape: .* 10 x 10 image .*0 of 4"):
        check_on_image(points - 50, (10, 10))
    with pytest.raises(ImageError, match="too small"):
        check_on_image(points, (1, 50))


def test_a_tracked_face_that_leaves_the_frame_is_lost(model, train):
    image = train.images[0]
    frames = [cv2.warpAffine(image, np.float32([[1, 0, 25 * k], [0, 1, 0]]), (256, 256)) for k in range(14)]
    tracker = Tracker(model, box_kind="landmarks", detector=lambda frame: np.zeros((0, 4)))
    tracker.start(box=bounding_box(train.shapes[0]))
    states = [tracker.update(frame).state for frame in frames]
    assert states[0] == "reacquired" and states[-1] == "lost"
