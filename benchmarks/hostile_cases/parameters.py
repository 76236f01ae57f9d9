"""Hostile parameters: options of the wrong type or range, sizes past the limits, model files that
load but are broken, degenerate training data, and fits from starts off the image (issue 18, parts
2-6 for the models, fitters, warps, features, detection, tracking and the Facemark adapter).

Small models are trained once per :func:`cases` call, when a case first needs them, on 15 images of
``data/synthetic/train``.
"""

import copy
import math
import os
from pathlib import Path

import cv2
import numpy as np

import aam
from aam.appearance import AppearanceModel
from aam.asm import ASM
from aam.boxes import shape_in_box
from aam.detection import best_match, detect_faces
from aam.evaluation import bounding_box
from aam.facemark import createFacemarkAAM
from aam.features import compute_features, downscale, n_channels
from aam.fitting import Fitter, parse_criteria, start_offsets
from aam.geometry import apply_similarity, invert_similarity, similarity_matrix
from aam.model import AAM
from aam.model_file import read_model_file
from aam.pca import PCA
from aam.procrustes import align, generalized_procrustes
from aam.shape_model import ShapeModel
from aam.texture_model import TextureModel
from aam.tracking import LandmarkSmoother, OneEuroFilter, Tracker, calibrate_tracking
from aam.warp import PiecewiseAffineWarp, triangulate

from . import Case

DATA = Path(__file__).resolve().parents[2] / "data" / "synthetic" / "train"
COUNT_EPS = cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS


def cases(folder):
    folder = Path(folder)
    cache = {}

    def data():
        if "data" not in cache:
            d = aam.load_dataset(str(DATA))
            cache["data"] = ([d.images[i] for i in range(15)], [d.shapes[i] for i in range(15)])
        return cache["data"]

    def images():
        return data()[0]

    def shapes():
        return data()[1]

    def model():
        if "aam" not in cache:
            cache["aam"] = AAM.train(images(), shapes(), detector=False, start_regression={"n_samples": 2})
        return cache["aam"]

    def asm():
        if "asm" not in cache:
            cache["asm"] = ASM.train(images(), shapes())
        return cache["asm"]

    def saved(kind):
        """A copy of the model file's (meta, arrays) of the AAM or the ASM, and its path."""
        key = f"file_{kind}"
        if key not in cache:
            path = str(folder / f"{kind}.npz")
            (model() if kind == "AAM" else asm()).save(path)
            cache[key] = (path, read_model_file(path))
        path, (meta, arrays) = cache[key]
        return path, copy.deepcopy(meta), {k: v.copy() for k, v in arrays.items()}

    def image():
        return images()[0]

    def box():
        return bounding_box(shapes()[0])

    def fit(**options):
        return lambda: model().fit(image(), box=options.pop("box", box()), **options)

    def fit_asm(**options):
        return lambda: asm().fit(image(), box=options.pop("box", box()), **options)

    def train(**options):
        options.setdefault("detector", False)
        options.setdefault("start_regression", {"n_samples": 2})
        return lambda: AAM.train(images(), shapes(), **options)

    def train_asm(**options):
        return lambda: ASM.train(images(), shapes(), **options)

    def cached_then(first, then):
        """A fit with valid settings (which the model keeps), then one with `then`'s."""
        def run():
            model().fit(image(), box=box(), **first)
            return model().fit(image(), box=box(), **then)
        return run

    def broken(kind, change):
        """The model file's content changed by `change(meta, arrays)`, loaded by the kind's class."""
        def run():
            path, meta, arrays = saved(kind)
            change(meta, arrays)
            cls = AAM if kind == "AAM" else ASM
            return cls.from_model_file(path, meta, arrays)
        return run

    def set_array(key, value):
        def change(meta, arrays):
            arrays[key] = value(arrays[key]) if callable(value) else value
        return change

    def set_meta(keys, value):
        def change(meta, arrays):
            target = meta
            for k in keys[:-1]:
                target = target[k]
            target[keys[-1]] = value
        return change

    def with_nan(a):
        a = np.array(a, dtype=np.float64 if a.dtype != np.float32 else np.float32)
        a.flat[0] = np.nan
        return a

    def tracker(**options):
        options.setdefault("box_kind", "landmarks")
        return lambda: Tracker(model(), **options)

    def far_shape(dx):
        return shapes()[0] + [dx, 0.0]

    def identical_shapes():
        return [shapes()[0].copy() for _ in range(15)]

    def pose_only_shapes():
        s0 = shapes()[0]
        centre = s0.mean(axis=0)
        out = []
        for k in range(15):
            angle, scale = 0.05 * k, 0.8 + 0.02 * k
            a, b = scale * math.cos(angle), scale * math.sin(angle)
            out.append(apply_similarity(s0 - centre, (a, b, 0.0, 0.0)) + centre + [k - 7.0, 3.0 - k / 2])
        return out

    def tracking_off_the_frame():
        """A face that walks off the right edge, 25 px a frame: the tracker follows, then loses it."""
        frames = [cv2.warpAffine(image(), np.float32([[1, 0, 25 * k], [0, 1, 0]]), (256, 256)) for k in range(14)]
        t = Tracker(model(), box_kind="landmarks", detector=lambda frame: np.zeros((0, 4)))
        t.start(box=box())
        states = [t.update(frame).state for frame in frames]
        if states[-1] != "lost":
            raise AssertionError(f"states {states}")
        return states

    def broken_calibration():
        """A stored calibration entry of the tracker's settings, without its thresholds."""
        config = Tracker(model(), box_kind="landmarks").config()
        model().meta["tracking"] = {"calibrations": [{"config": config}]}
        try:
            return Tracker(model(), box_kind="landmarks")
        finally:
            model().meta.pop("tracking")

    def diverged(result):
        if result.status != "diverged" or result.converged:
            raise AssertionError(f"status {result.status}")
        return result

    def calibrate(**options):
        return lambda: calibrate_tracking(model(), images()[:4], shapes()[:4], store=False, **options)

    def warp():
        if "warp" not in cache:
            cache["warp"] = PiecewiseAffineWarp.from_shape(shapes()[0], n_pixels=800)
        return cache["warp"]

    def facemark_fit(**options):
        return lambda: createFacemarkAAM(model(), box_kind="landmarks", **options).fit(image(), [box()])

    gray = lambda: aam.validation.as_gray(image())  # noqa: E731
    nan = float("nan")

    c = []
    add = lambda name, run, expect="error": c.append(Case(name, run, expect))  # noqa: E731

    # -- 3. options of the wrong type or value: AAM fit and fitter ----------------------------------
    add("fit method=['aic']", fit(method=["aic"]))
    add("fit method=None", fit(method=None))
    add("fit method='AIC'", fit(method="AIC"))
    add("fit prior=np.array([1, 2])", fit(prior=np.array([1, 2])))
    add("fit prior='no'", fit(prior="no"))
    add("fit prior=1 after prior=True", cached_then({"prior": True}, {"prior": 1}))
    add("fit prior=None", fit(prior=None))
    add("fit prior=np.True_", fit(prior=np.True_), "ok")
    add("fit n_starts='3'", fit(n_starts="3"))
    add("fit n_starts=2.5", fit(n_starts=2.5))
    add("fit n_starts=0", fit(n_starts=0))
    add("fit n_starts=True", fit(n_starts=True))
    add("fit n_starts=10**6", fit(n_starts=10 ** 6))
    add("fit n_starts=np.int64(3)", fit(n_starts=np.int64(3)), "ok")
    add("fit n_starts=3.0", fit(n_starts=3.0), "ok")
    add("fit regress='yes'", fit(regress="yes"))
    add("fit regress=1", fit(regress=1))
    add("fit keep_history='no'", fit(keep_history="no"))
    add("fit keep_history=None", fit(keep_history=None))
    add("fit criteria max_iter 10**9", fit(criteria=(COUNT_EPS, 10 ** 9, 0.1)))
    add("fit criteria max_iter '30'", fit(criteria=(COUNT_EPS, "30", 0.2)))
    add("fit criteria max_iter 2.5", fit(criteria=(COUNT_EPS, 2.5, 0.2)))
    add("fit criteria eps 'x'", fit(criteria=(COUNT_EPS, 30, "x")))
    add("fit criteria eps nan", fit(criteria=(COUNT_EPS, 30, nan)))
    add("fit criteria eps inf, count only", fit(criteria=(cv2.TERM_CRITERIA_COUNT, 5, float("inf"))), "ok")
    add("fit criteria type 'count'", fit(criteria=("count", 30, 0.2)))
    add("fit criteria type 2.0**70", fit(criteria=(2.0 ** 70, 30, 0.2)))
    add("fit criteria='fast'", fit(criteria="fast"))
    add("fit criteria (3, 30)", fit(criteria=(3, 30)))
    add("fit n_shape=-1", fit(n_shape=-1))
    add("fit n_shape='3'", fit(n_shape="3"))
    add("fit n_shape=True", cached_then({"n_shape": 1}, {"n_shape": True}))
    add("fit n_shape 3 values for 2 levels", fit(n_shape=[1, 2, 3]))
    add("fit n_appearance=nan", fit(n_appearance=nan))
    add("fit n_appearance=[[1, 2]]", fit(n_appearance=[[1, 2]]))
    add("fitter levels=5", lambda: model().fitter(levels=5))
    add("fitter levels=[1, 0]", lambda: model().fitter(levels=[1, 0]))
    add("fitter levels='0'", lambda: model().fitter(levels="0"))
    add("fitter levels=[]", lambda: model().fitter(levels=[]))
    add("Fitter(model='aam')", lambda: Fitter("aam"))
    add("fit box='abc'", fit(box="abc"))
    add("fit box=(0, 0, -5, 10)", fit(box=(0, 0, -5, 10)))
    add("fit box with nan", fit(box=(nan, 0, 10, 10)))
    add("fit box (1, 2, 3)", fit(box=(1, 2, 3)))
    add("fit box=None, no initial shape: detects the face", fit(box=None), "ok")
    add("fit box=None on a blank image", lambda: model().fit(np.full((120, 160), 128, np.uint8)))
    add("fit n_finalists=0", fit(n_starts=5, n_finalists=0))
    add("fit n_finalists='3'", fit(n_starts=5, n_finalists="3"))
    add("fit n_finalists=10**6", fit(n_starts=5, n_finalists=10 ** 6))
    add("fit n_finalists=9 of 5 starts", fit(n_starts=5, n_finalists=9), "ok")
    add("fit prior_weight=-1", fit(prior_weight=-1))
    add("fit prior_weight=nan", fit(prior_weight=nan))
    add("fit prior_weight=inf", fit(prior_weight=float("inf")))
    add("fit prior_weight=1e9", fit(prior_weight=1e9))
    add("fit prior_weight='12'", fit(prior_weight="12"))
    add("fit prior_weight=True", fit(prior_weight=True))
    add("fit prior_weight=0", fit(prior_weight=0), "ok")
    add("fit prior_weight=np.float32(12)", fit(prior_weight=np.float32(12)), "ok")
    add("fit prior_weight=1e6", fit(prior_weight=1e6), "ok")
    add("fit initial_shape 3 points", lambda: model().fit(image(), initial_shape=np.zeros((3, 2))))
    add("fit initial_shape with nan", lambda: model().fit(image(), initial_shape=with_nan(shapes()[0])))
    add("fit initial_shape 'shape'", lambda: model().fit(image(), initial_shape="shape"))
    add("fit image=None", lambda: model().fit(None, box=box()))
    add("fit image list", lambda: model().fit([[1, 2], [3, 4]], box=box()))
    add("fit image empty", lambda: model().fit(np.zeros((0, 0), np.uint8), box=box()))
    add("fit image bool", lambda: model().fit(np.zeros((256, 256), bool), box=box()))
    add("fit image 5 channels", lambda: model().fit(np.zeros((256, 256, 5), np.uint8), box=box()))
    add("fit image with nan", lambda: model().fit(np.full((256, 256), nan, np.float32), box=box()))
    add("start_offsets('x')", lambda: start_offsets("x"))
    add("parse_criteria([1, 2, 3, 4])", lambda: parse_criteria([1, 2, 3, 4]))

    # -- synthesize, sample, project, shape_from_box, default_pose -----------------------------------
    add("synthesize level=99", lambda: model().synthesize(level=99))
    add("synthesize level='0'", lambda: model().synthesize(level="0"))
    add("synthesize level=1.5", lambda: model().synthesize(level=1.5))
    add("synthesize level=-1", lambda: model().synthesize(level=-1), "ok")
    add("synthesize c=['a']", lambda: model().synthesize(c=["a"]))
    add("synthesize c too long", lambda: model().synthesize(c=np.ones(500)))
    add("synthesize c nan", lambda: model().synthesize(c=[nan]))
    add("synthesize b='x'", lambda: model().synthesize(b="x"))
    add("synthesize pose (1, 2, 3)", lambda: model().synthesize(pose=(1, 2, 3)))
    add("synthesize pose nan", lambda: model().synthesize(pose=(nan, 0, 10, 10)))
    add("synthesize image_size 10**6 x 10**6", lambda: model().synthesize(image_size=(10 ** 6, 10 ** 6)))
    add("synthesize image_size (-5, 10)", lambda: model().synthesize(image_size=(-5, 10)))
    add("synthesize image_size 'big'", lambda: model().synthesize(image_size="big"))
    add("synthesize pose far away, no size", lambda: model().synthesize(pose=(100.0, 0.0, 1e7, 1e7)))
    add("synthesize pose huge scale", lambda: model().synthesize(pose=(1e9, 0.0, 0.0, 0.0), image_size=(64, 64)),
        "ok")
    add("synthesize image='x'", lambda: model().synthesize(image="x"))
    add("sample level=5", lambda: model().sample(image(), shapes()[0], level=5))
    add("sample points wrong count", lambda: model().sample(image(), shapes()[0][:10]))
    add("project image=None", lambda: model().project(None, shapes()[0]))
    add("project level='x'", lambda: model().project(image(), shapes()[0], level="x"))
    add("shape_from_box kind='face'", lambda: model().shape_from_box(box(), kind="face"))
    add("shape_from_box kind=['landmarks']", lambda: model().shape_from_box(box(), kind=["landmarks"]))
    add("shape_from_box detector, none learnt", lambda: model().shape_from_box(box(), kind="detector"))
    add("default_pose image_size (0, 0)", lambda: model().default_pose((0, 0)))
    add("default_pose image_size 2**20 squared", lambda: model().default_pose((2 ** 20, 2 ** 20)))

    # -- AAM.train options ------------------------------------------------------------------------
    add("train n_shape_modes=-1", train(n_shape_modes=-1))
    add("train n_shape_modes='3'", train(n_shape_modes="3"))
    add("train n_shape_modes=2.5", train(n_shape_modes=2.5))
    add("train scales=(nan, 1)", train(scales=(nan, 1.0)))
    add("train scales=(0.5, 2)", train(scales=(0.5, 2.0)))
    add("train scales=()", train(scales=()))
    add("train scales='ab'", train(scales="ab"))
    add("train scales=0.5", train(scales=0.5))
    add("train scales=(0.5, 0.5, 1)", train(scales=(0.5, 0.5, 1.0)))
    add("train scales 20 levels", train(scales=np.linspace(0.2, 1.0, 20)))
    add("train frame_pixels=-100", train(frame_pixels=-100))
    add("train frame_pixels=10**9", train(frame_pixels=10 ** 9))
    add("train frame_pixels='big'", train(frame_pixels="big"))
    add("train frame_pixels=nan", train(frame_pixels=nan))
    add("train frame_pixels=3", train(frame_pixels=3))

    # training sets: what AAM.train / ASM.train take instead of two lists
    def corrupt_folder():
        target = folder / "corrupt_training_set"
        target.mkdir(exist_ok=True)
        for i, (im, s) in enumerate(zip(images()[:4], shapes()[:4])):
            cv2.imwrite(str(target / f"f{i}.png"), im)
            aam.write_pts(target / f"f{i}.pts", s)
        (target / "f2.png").write_bytes(b"\x89PNG\r\n\x1a\n not really")
        return str(target)

    class Changing:                   # a re-iterable whose pairs change between passes
        def __init__(self):
            self.passes = 0

        def __iter__(self):
            self.passes += 1
            return iter([(im, s + self.passes) for im, s in zip(images()[:6], shapes()[:6])])

    add("train from an iterator of pairs", lambda: AAM.train(iter(list(zip(images(), shapes())))))
    add("ASM train from a generator", lambda: ASM.train((p for p in zip(images(), shapes()))))
    add("train from a folder that does not exist", lambda: AAM.train(str(folder / "no such folder")))
    add("train from a folder with a corrupt image", lambda: AAM.train(corrupt_folder(), detector=False))
    add("ASM train from a folder with a corrupt image", lambda: ASM.train(corrupt_folder()))
    add("train from pairs that are not pairs", lambda: AAM.train([images()[0]] * 3))
    add("train from (image, points, extra) triples", lambda: AAM.train([(im, s, 0) for im, s in zip(images(), shapes())]))
    add("train from pairs with NaN points", lambda: AAM.train([(im, s * nan) for im, s in zip(images(), shapes())]))
    add("train from a re-iterable that changes", lambda: AAM.train(Changing(), detector=False))
    add("train from the number 42", lambda: AAM.train(42))
    add("train from a string that is no folder", lambda: AAM.train("not a folder at all"))
    add("train jobs=2 from a folder with a corrupt image", lambda: AAM.train(corrupt_folder(), detector=False, jobs=2))
    add("TextureModel train_batches of no batch", lambda: TextureModel.train_batches([]))
    add("TextureModel train_batches of changing widths",
        lambda: TextureModel.train_batches([np.ones((4, 10)) * np.arange(10), np.ones((4, 12))]))
    add("TextureModel train_batches with NaN", lambda: TextureModel.train_batches([np.full((4, 10), nan)]))
    add("train shape_variance=1.5", train(shape_variance=1.5))
    add("train shape_variance='x'", train(shape_variance="x"))
    add("train texture_variance=0", train(texture_variance=0))
    add("train appearance_variance=nan", train(appearance_variance=nan))
    add("train max_texture_modes=-3", train(max_texture_modes=-3))
    add("train n_texture_modes=2.5", train(n_texture_modes=2.5))
    add("train triangles index 500 of 68", train(triangles=[[0, 1, 500]]))
    add("train triangles float", train(triangles=np.array([[0.5, 1, 2]])))
    add("train triangles (5, 2)", train(triangles=np.zeros((5, 2), int)))
    add("train triangles 'abc'", train(triangles="abc"))
    add("train features='hog'", train(features="hog"))
    add("train features=['igo']", train(features=["igo"]))
    add("train detector='no'", train(detector="no"))
    add("train start_regression='yes'", train(start_regression="yes"))
    add("train start_regression n_samples 10**6", train(start_regression={"n_samples": 10 ** 6}))
    add("train start_regression n_stages 10**6", train(start_regression={"n_stages": 10 ** 6, "n_samples": 2}))
    add("train start_regression seed 'x'", train(start_regression={"seed": "x", "n_samples": 2}))
    add("train start_regression ridge=True", train(start_regression={"ridge": True, "n_samples": 2}))
    add("train start_regression n_shape=-1", train(start_regression={"n_shape": -1, "n_samples": 2}))
    add("train start_regression perturbation nan", train(start_regression={"perturbation": nan, "n_samples": 2}))
    add("train start_regression bogus key", train(start_regression={"bogus": 1}))
    add("train progress='yes'", train(progress="yes"))
    add("train contours index 500", train(contours=[([0, 1, 500], False)]))
    add("train contours garbage", train(contours="garbage"))
    add("train one image", lambda: AAM.train(images()[:1], shapes()[:1], detector=False))
    add("train shapes of 2 points", lambda: AAM.train(images()[:3], [s[:2] for s in shapes()[:3]],
                                                        detector=False, start_regression=False))
    add("train shapes of different counts", lambda: AAM.train(images()[:3], [shapes()[0], shapes()[1][:10],
                                                                            shapes()[2]], detector=False))

    # -- 2. sizes past the limits -----------------------------------------------------------------
    add("warp frame 200000 x 200000", lambda: PiecewiseAffineWarp(shapes()[0], None, (200000, 200000)))
    add("warp frame_size ('a', 'b')", lambda: PiecewiseAffineWarp(shapes()[0], None, ("a", "b")))
    add("warp frame_size (2.5, 300)", lambda: PiecewiseAffineWarp(shapes()[0], None, (2.5, 300)))
    add("warp from_shape n_pixels 10**12", lambda: PiecewiseAffineWarp.from_shape(shapes()[0], n_pixels=1e12))
    add("warp from_shape scale inf", lambda: PiecewiseAffineWarp.from_shape(shapes()[0], scale=float("inf")))
    add("warp from_shape margin -5", lambda: PiecewiseAffineWarp.from_shape(shapes()[0], margin=-5))
    add("warp triangles index 500", lambda: PiecewiseAffineWarp(shapes()[0], [[0, 1, 500]]))
    add("warp render image_size 10**6 squared",
        lambda: warp().render(np.zeros(warp().n_pixels), shapes()[0], image_size=(10 ** 6, 10 ** 6)))
    add("warp render shape far away", lambda: warp().render(np.zeros(warp().n_pixels), shapes()[0] * 1e5))
    add("warp sample interpolation 'x'", lambda: warp().sample(gray(), shapes()[0], interpolation="x"))
    add("warp sample bool image", lambda: warp().sample(np.zeros((64, 64), bool), shapes()[0]))
    add("warp gradient wrong length", lambda: warp().gradient(np.zeros(7)))
    add("warp jacobian wrong size", lambda: warp().jacobian(np.zeros((2, 7))))
    add("triangulate collinear", lambda: triangulate([[0, 0], [1, 1], [2, 2]]))
    add("triangulate subnormal", lambda: triangulate([[0, 0], [5e-324, 0], [0, 5e-324], [1e-323, 1.5e-323]]), "ok")
    add("triangulate near the float's end",
        lambda: triangulate([[-1.7e308, -1.7e308], [1.7e308, -1e308], [0, 1.7e308]]), "ok")
    add("triangulate coincident", lambda: triangulate([[3, 3]] * 5))
    add("triangulate 10**5 points", lambda: triangulate(np.random.default_rng(0).random((10 ** 5, 2))), "ok")
    add("shape project n_iter 10**9", lambda: model().shape_model.project(shapes()[0], n_iter=10 ** 9))
    add("procrustes max_iter 10**9", lambda: generalized_procrustes(identical_shapes(), max_iter=10 ** 9))
    add("procrustes tol -1", lambda: generalized_procrustes(shapes(), tol=-1))

    # -- 5. degenerate training data ---------------------------------------------------------------
    add("AAM train identical shapes", lambda: AAM.train(images(), identical_shapes(), detector=False,
                                                         start_regression={"n_samples": 2}))
    add("AAM train shapes differing by pose only", lambda: AAM.train(images(), pose_only_shapes(), detector=False,
                                                                      start_regression={"n_samples": 2}))
    add("AAM train identical images and shapes",
        lambda: AAM.train([image()] * 15, identical_shapes(), detector=False, start_regression=False))
    add("ASM train identical shapes", lambda: ASM.train(images(), identical_shapes()))
    add("ASM train shapes differing by pose only", lambda: ASM.train(images(), pose_only_shapes()))
    add("ShapeModel train identical", lambda: ShapeModel.train(identical_shapes()))
    add("ShapeModel train n_modes=-1", lambda: ShapeModel.train(shapes(), n_modes=-1))
    add("PCA fit identical rows", lambda: PCA.fit(np.ones((10, 5)) * 3.0))
    add("PCA fit rows equal to float noise", lambda: PCA.fit(np.ones((10, 5)) + 1e-17 * np.arange(50).reshape(10, 5)))
    add("PCA fit n_modes=-1", lambda: PCA.fit(np.random.default_rng(0).normal(size=(10, 5)), n_modes=-1))
    add("PCA fit variance=2", lambda: PCA.fit(np.random.default_rng(0).normal(size=(10, 5)), variance=2))
    add("PCA fit max_modes 'x'", lambda: PCA.fit(np.random.default_rng(0).normal(size=(10, 5)), max_modes="x"))
    add("PCA fit 1-D data", lambda: PCA.fit(np.arange(5.0)))
    add("PCA instance ['a']", lambda: PCA.fit(np.random.default_rng(0).normal(size=(10, 5))).instance(["a"]))
    add("PCA project wrong length", lambda: PCA.fit(np.random.default_rng(0).normal(size=(10, 5))).project(
        np.zeros(3)))
    add("TextureModel train identical", lambda: TextureModel.train(np.ones((10, 50))))
    add("AppearanceModel train zero parameters",
        lambda: AppearanceModel.train(np.zeros((10, 2)), np.zeros((10, 3)), [1.0, 1.0], [1.0, 1.0, 1.0]))

    # -- 6. fits that cannot be right -----------------------------------------------------------
    add("AAM fit box 10,000 px off the image", fit(box=(10000.0, 10000.0, 100.0, 100.0)))
    add("AAM fit initial shape 10**6 px away", lambda: model().fit(image(), initial_shape=far_shape(1e6)))
    add("AAM fit box 10**6 px wide", fit(box=(-5e5, -5e5, 1e6, 1e6)))
    add("AAM fit box half off the image", fit(box=(-60.0, 60.0, 130.0, 130.0)), "ok")
    add("AAM fit poic box 10,000 px off", fit(method="poic", box=(10000.0, 0.0, 100.0, 100.0)))
    add("ASM fit box 10,000 px off the image", fit_asm(box=(10000.0, 10000.0, 100.0, 100.0)))
    add("ASM fit initial shape 10**6 px away", lambda: asm().fit(image(), initial_shape=far_shape(1e6)))
    add("ASM fit box half off the image", fit_asm(box=(-60.0, 60.0, 130.0, 130.0)), "ok")
    add("tracking a face off the frame", tracking_off_the_frame, "ok")
    add("AAM fit box of 1e-3 px: diverged", lambda: diverged(model().fit(image(), box=(100, 100, 1e-3, 1e-3))), "ok")
    add("ASM fit box of 1e-3 px: diverged", lambda: diverged(asm().fit(image(), box=(100, 100, 1e-3, 1e-3))), "ok")
    add("AAM fit a 1 x 50 image", lambda: model().fit(np.zeros((1, 50), np.uint8), box=(0, 0, 2, 2)))

    # -- 4. model files that load but are broken ---------------------------------------------------
    add("AAM file: nan in the mean shape", broken("AAM", set_array("shape_mean", with_nan)))
    add("AAM file: nan in a texture mean", broken("AAM", set_array("level1_texture_mean", with_nan)))
    add("AAM file: zero shape variances", broken("AAM", set_array("shape_variances", np.zeros_like)))
    add("AAM file: negative texture variance", broken("AAM", set_array("level0_texture_variances", lambda a: -a)))
    add("AAM file: nan total variance", broken("AAM", set_array("shape_total_variance", np.array(nan))))
    add("AAM file: contour index past the last point", broken("AAM", set_meta(["contours"], [[[0, 1, 68], False]])))
    add("AAM file: box_init of 2 values", broken("AAM", set_meta(["training", "box_init", "landmarks"], [1.0, 0.0])))
    add("AAM file: box_init nan", broken("AAM", set_meta(["training", "box_init", "landmarks"], [nan, 0.0, 0.0])))
    add("AAM file: box_init scale 0", broken("AAM", set_meta(["training", "box_init", "landmarks"], [0.0, 0.0, 0.0])))
    add("AAM file: box_init a string", broken("AAM", set_meta(["training", "box_init"], "box")))
    add("AAM file: detector box_init malformed", broken("AAM", set_meta(["training", "box_init", "detector"], "x")))
    add("AAM file: reference pose of zero scale", broken("AAM", set_array("level0_reference_pose", np.zeros(4))))
    add("AAM file: reference pose of 3 values", broken("AAM", set_array("level0_reference_pose", np.ones(3))))
    add("AAM file: triangles out of range", broken("AAM", set_array("triangles", lambda t: t + 100)))
    add("AAM file: triangles negative", broken("AAM", set_array("triangles", lambda t: t - 100)))
    add("AAM file: triangles float", broken("AAM", set_array("triangles", lambda t: t + 0.5)))
    add("AAM file: texture components of the wrong size",
        broken("AAM", set_array("level0_texture_components", lambda a: a[:, :-3])))
    add("AAM file: texture variances of the wrong length",
        broken("AAM", set_array("level0_texture_variances", lambda a: a[:-1])))
    add("AAM file: appearance components of the wrong size",
        broken("AAM", set_array("level1_appearance_components", lambda a: a[:, 1:])))
    add("AAM file: appearance shape sigmas of the wrong length",
        broken("AAM", set_array("level1_appearance_shape_sigmas", lambda a: a[:-1])))
    add("AAM file: appearance shape weight nan", broken("AAM", set_array("level1_appearance_shape_weight",
                                                                          np.array(nan))))
    add("AAM file: texture intensity nan", broken("AAM", set_array("level1_texture_intensity", with_nan)))
    add("AAM file: reference shape of the wrong size",
        broken("AAM", set_array("level1_reference_shape", lambda a: a[:-1])))
    add("AAM file: reference shape nan", broken("AAM", set_array("level1_reference_shape", with_nan)))
    add("AAM file: frame 200000 x 200000",
        broken("AAM", lambda meta, arrays: meta["levels"][1].__setitem__("frame_size", [200000, 200000])))
    add("AAM file: frame size negative",
        broken("AAM", lambda meta, arrays: meta["levels"][1].__setitem__("frame_size", [-5, 40])))
    add("AAM file: scales decreasing", broken("AAM", lambda meta, arrays: meta["levels"][0].__setitem__("scale", 2.0)))
    add("AAM file: scales not increasing",
        broken("AAM", lambda meta, arrays: meta["levels"][1].__setitem__("scale", meta["levels"][0]["scale"])))
    add("AAM file: scale nan", broken("AAM", lambda meta, arrays: meta["levels"][0].__setitem__("scale", nan)))
    add("AAM file: scale a string", broken("AAM", lambda meta, arrays: meta["levels"][0].__setitem__("scale", "x")))
    add("AAM file: 100 levels", broken("AAM", lambda meta, arrays: meta.__setitem__("levels", meta["levels"] * 50)))
    add("AAM file: features 'hog'", broken("AAM", set_meta(["features"], "hog")))
    add("AAM file: mean_training_scale nan", broken("AAM", set_meta(["training", "mean_training_scale"], nan)))
    add("AAM file: mean_training_scale a string", broken("AAM", set_meta(["training", "mean_training_scale"], "x")))
    add("AAM file: n_points a string", broken("AAM", set_meta(["n_points"], "x")))
    for label, weights in (("-1", {"aic": -1}), ("nan", {"aic": nan}), ("a string", {"aic": "12"}),
                           ("of a method 'hog'", {"hog": 12}), ("a list", [12])):
        add(f"AAM file: fit_defaults prior_weight {label}",
            broken("AAM", set_meta(["training", "fit_defaults"], {"prior_weight": weights})))
    add("AAM file: start regression stage nan", broken("AAM", set_array("start_stage0", with_nan)))
    add("AAM file: start regression n_shape past the modes", broken("AAM", set_meta(["start_regression", "n_shape"],
                                                                                   999)))
    add("AAM file: start regression 10**9 stages", broken("AAM", set_meta(["start_regression", "n_stages"], 10 ** 9)))
    add("AAM file: tracking calibration malformed",
        broken("AAM", set_meta(["training", "tracking"], {"calibrations": [{"config": 1, "residual": "x"}]})))
    add("AAM file: texture shape 3-D", broken("AAM", lambda meta, arrays: meta["levels"][0].__setitem__(
        "texture_shape", [1, 2, 3])))
    add("AAM file: shape components nan", broken("AAM", set_array("shape_components", with_nan)))
    add("AAM file: shape components not orthonormal",
        broken("AAM", set_array("shape_components", lambda a: a * 3.0)))
    add("AAM file: intact", broken("AAM", lambda meta, arrays: None), "ok")
    add("ASM file: nan in the mean shape", broken("ASM", set_array("shape_mean", with_nan)))
    add("ASM file: zero shape variances", broken("ASM", set_array("shape_variances", np.zeros_like)))
    add("ASM file: contour index past the last point", broken("ASM", set_meta(["contours"], [[[0, 1, 68], False]])))
    add("ASM file: box_init scale 0", broken("ASM", set_meta(["training", "box_init", "landmarks"], [0.0, 0.0, 0.0])))
    add("ASM file: 100 levels", broken("ASM", set_meta(["n_levels"], 100)))
    add("ASM file: reference scale inf", broken("ASM", set_meta(["reference_scale"], float("inf"))))
    add("ASM file: shape quantile 2", broken("ASM", set_meta(["training", "shape_quantile"], 2.0)))
    add("ASM file: noise -1", broken("ASM", set_meta(["training", "noise"], -1.0)))
    add("ASM file: noise a string", broken("ASM", set_meta(["training", "noise"], "x")))
    add("ASM file: n_shape garbage", broken("ASM", set_meta(["training", "n_shape"], "x")))
    add("ASM file: search_length 10**9", broken("ASM", set_meta(["search_length"], 10 ** 9)))
    add("ASM file: profile icov nan", broken("ASM", set_array("level0_profile_icov", with_nan)))
    add("ASM file: intact", broken("ASM", lambda meta, arrays: None), "ok")

    # -- ASM training and fitting options ---------------------------------------------------------
    add("ASM train levels=0", train_asm(levels=0))
    add("ASM train levels=100", train_asm(levels=100))
    add("ASM train levels='4'", train_asm(levels="4"))
    add("ASM train profile_length=4", train_asm(profile_length=4))
    add("ASM train profile_length=10**6+1", train_asm(profile_length=10 ** 6 + 1))
    add("ASM train search_length=10**6", train_asm(search_length=10 ** 6))
    add("ASM train regularisation=inf", train_asm(regularisation=float("inf")))
    add("ASM train shape_quantile='x'", train_asm(shape_quantile="x"))
    add("ASM train noise=-1", train_asm(noise=-1.0))
    add("ASM train noise='x'", train_asm(noise="x"))
    add("ASM train face_size=nan", train_asm(face_size=nan))
    add("ASM train face_size='big'", train_asm(face_size="big"))
    add("ASM train n_shape_modes=-1", train_asm(n_shape_modes=-1))
    add("ASM train contours index 500", train_asm(contours=[([0, 1, 500], False)]))
    add("ASM fit n_starts=10", fit_asm(n_starts=10))
    add("ASM fit n_starts='2'", fit_asm(n_starts="2"))
    add("ASM fit criteria max_iter 10**9", fit_asm(criteria=(COUNT_EPS, 10 ** 9, 0.1)))
    add("ASM fit method=['asm']", fit_asm(method=["asm"]))
    add("ASM fit keep_history='no'", fit_asm(keep_history="no"))
    add("ASM fit regress='no'", lambda: asm().fitter().fit(image(), box=box(), regress="no"))
    add("ASM fit n_shape=True", lambda: (asm().fit(image(), box=box(), n_shape=1),
                                          asm().fit(image(), box=box(), n_shape=True)))
    add("ASM start_shapes n_starts='x'", lambda: asm().start_shapes(box(), "x"))
    add("ASM start_shapes n_starts=100", lambda: asm().start_shapes(box(), 100))
    add("ASM shape_from_box kind=5", lambda: asm().shape_from_box(box(), kind=5))
    add("ASM fit n_starts=np.int64(2)", fit_asm(n_starts=np.int64(2)), "ok")

    # -- tracker, calibration, smoothing ---------------------------------------------------------
    add("Tracker model='aam'", lambda: Tracker("aam"))
    add("Tracker method=['poic']", tracker(method=["poic"]))
    add("Tracker reacquire_method='x'", tracker(reacquire_method="x"))
    add("Tracker criteria max_iter 10**9", tracker(criteria=(COUNT_EPS, 10 ** 9, 0.1)))
    add("Tracker criteria 'x'", tracker(criteria="x"))
    add("Tracker motion='fast'", tracker(motion="fast"))
    add("Tracker motion=nan", tracker(motion=nan))
    add("Tracker reacquire_starts='x'", tracker(reacquire_starts="x"))
    add("Tracker reacquire_starts=10**6", tracker(reacquire_starts=10 ** 6))
    add("Tracker reacquire_starts=0", tracker(reacquire_starts=0))
    add("Tracker redetect_every=0", tracker(redetect_every=0))
    add("Tracker redetect_every='x'", tracker(redetect_every="x"))
    add("Tracker redetect_every=2.5", tracker(redetect_every=2.5))
    add("Tracker box_kind='x'", tracker(box_kind="x"))
    add("Tracker fps=-1", tracker(fps=-1))
    add("Tracker fps=nan", tracker(fps=nan))
    add("Tracker max_candidates='x'", tracker(max_candidates="x"))
    add("Tracker max_candidates=0", tracker(max_candidates=0))
    add("Tracker thresholds residual 'x'", tracker(thresholds={"residual": "x", "mahalanobis": 3.0}))
    add("Tracker thresholds residual nan", tracker(thresholds={"residual": nan, "mahalanobis": 3.0}))
    add("Tracker thresholds 'x'", tracker(thresholds="x"))
    add("Tracker smoothing='kalman'", tracker(smoothing="kalman"))
    add("Tracker smoothing={'freq': 'x'}", tracker(smoothing={"freq": "x"}))
    add("Tracker smoothing={'bogus': 1}", tracker(smoothing={"bogus": 1}))
    add("Tracker detector='x'", tracker(detector="x"))
    add("Tracker n_shape='x'", tracker(n_shape="x"))
    add("Tracker n_appearance=-2", tracker(n_appearance=-2))
    add("Tracker levels=9", tracker(levels=9))
    add("Tracker levels='x'", tracker(levels="x"))
    add("Tracker update('frame')", lambda: tracker()().update("frame"))
    add("Tracker detector returns garbage", lambda: Tracker(model(), detector=lambda f: "garbage").update(image()))
    add("Tracker detector returns (K, 3)", lambda: Tracker(model(), detector=lambda f: np.zeros((2, 3))).update(
        image()))
    add("Tracker start box='x'", lambda: tracker()().start(box="x"))
    add("Tracker start box_kind='x'", lambda: tracker()().start(box=box(), box_kind="x"))
    add("Tracker start shape wrong count", lambda: tracker()().start(shape=np.zeros((3, 2))))
    add("Tracker calibrated from a broken stored entry", broken_calibration)
    add("calibrate n_images='x'", calibrate(n_images="x"))
    add("calibrate n_images=0", calibrate(n_images=0))
    add("calibrate quantile=200", calibrate(quantile=200))
    add("calibrate perturbation=nan", calibrate(perturbation=nan))
    add("calibrate margin='x'", calibrate(margin="x"))
    add("calibrate store='yes'", lambda: calibrate_tracking(model(), images()[:4], shapes()[:4], store="yes"))
    add("calibrate bogus tracker option", calibrate(bogus=1))
    add("calibrate tracker='x'", calibrate(tracker="x"))
    add("calibrate lengths differ", lambda: calibrate_tracking(model(), images()[:4], shapes()[:3], store=False))
    add("calibrate seed 'x'", calibrate(seed="x"))
    add("OneEuroFilter freq=True", lambda: OneEuroFilter(freq=True))
    add("OneEuroFilter freq=inf", lambda: OneEuroFilter(freq=float("inf")))
    add("OneEuroFilter beta=-1", lambda: OneEuroFilter(beta=-1))
    add("OneEuroFilter min_cutoff='x'", lambda: OneEuroFilter(min_cutoff="x"))
    add("OneEuroFilter gap='x'", lambda: (lambda f: (f(np.zeros((3, 2))), f(np.ones((3, 2)), gap="x")))(
        OneEuroFilter()))
    add("OneEuroFilter shape changes", lambda: (lambda f: (f(np.zeros((3, 2))), f(np.ones((4, 2)))))(OneEuroFilter()))
    add("OneEuroFilter value 'x'", lambda: OneEuroFilter()("x"))
    add("LandmarkSmoother freq=0", lambda: LandmarkSmoother(freq=0))
    add("LandmarkSmoother beta='x'", lambda: LandmarkSmoother(beta="x"))
    add("LandmarkSmoother point count changes",
        lambda: (lambda s: (s(shapes()[0]), s(shapes()[0][:10])))(LandmarkSmoother()))
    add("LandmarkSmoother gap=0.5", lambda: (lambda s: (s(shapes()[0]), s(shapes()[0], gap=0.5)))(LandmarkSmoother()))

    # -- detection, Facemark, features, geometry, boxes -----------------------------------------
    add("detect_faces scale_factor=1.0", lambda: detect_faces(image(), scale_factor=1.0))
    add("detect_faces scale_factor='x'", lambda: detect_faces(image(), scale_factor="x"))
    add("detect_faces min_neighbors=-1", lambda: detect_faces(image(), min_neighbors=-1))
    add("detect_faces min_size=(-1, 5)", lambda: detect_faces(image(), min_size=(-1, 5)))
    add("detect_faces min_size='x'", lambda: detect_faces(image(), min_size="x"))
    add("detect_faces cascade path outside", lambda: detect_faces(image(), cascade="../../../etc/passwd"))
    add("detect_faces cascade=5", lambda: detect_faces(image(), cascade=5))
    add("detect_faces image='x'", lambda: detect_faces("x"))
    add("best_match reference of 3", lambda: best_match([[0, 0, 10, 10]], [1, 2, 3]))
    add("best_match zero-size boxes", lambda: best_match([[0, 0, 0, 0]], [0, 0, 0, 0]))
    add("createFacemarkAAM box_kind='x'", lambda: createFacemarkAAM(model(), box_kind="x"))
    add("createFacemarkAAM model='x'", lambda: createFacemarkAAM("x"))
    add("Facemark keep_history option", facemark_fit(keep_history=True))
    add("Facemark bogus option", facemark_fit(bogus=1))
    add("Facemark method 'x'", facemark_fit(method="x"))
    add("Facemark faces 'abc'", lambda: createFacemarkAAM(model(), box_kind="landmarks").fit(image(), "abc"))
    add("Facemark faces off the image", lambda: createFacemarkAAM(model(), box_kind="landmarks").fit(
        image(), [(5000, 5000, 50, 50)]))
    add("Facemark valid", facemark_fit(method="poic"), "ok")
    add("compute_features 'hog'", lambda: compute_features(gray(), "hog"))
    add("compute_features kind=None", lambda: compute_features(gray(), None))
    add("compute_features image 'x'", lambda: compute_features("x", "igo"))
    add("n_channels(5)", lambda: n_channels(5))
    add("downscale factor 0", lambda: downscale(gray(), 0))
    add("downscale factor nan", lambda: downscale(gray(), nan))
    add("downscale factor 'x'", lambda: downscale(gray(), "x"))
    add("similarity_matrix 3 values", lambda: similarity_matrix([1, 2, 3]))
    add("apply_similarity 3 values", lambda: apply_similarity(shapes()[0], [1, 2, 3]))
    add("invert_similarity nan", lambda: invert_similarity([nan, 0, 0, 0]))
    add("align weights 'x'", lambda: align(shapes()[0], shapes()[1], weights="x"))
    add("shape_in_box relation of 2", lambda: shape_in_box(model().shape_model.mean, box(), [1.0, 0.0]))
    add("shape_model instance pose (1, 2)", lambda: model().shape_model.instance(pose=(1, 2)))
    add("shape_model instance c 'x'", lambda: model().shape_model.instance(["x"]))
    add("shape_model project weights negative", lambda: model().shape_model.project(
        shapes()[0], weights=-np.ones(68)))
    add("shape_model project start 'x'", lambda: model().shape_model.project(shapes()[0], start="x"))
    add("texture project wrong shape", lambda: model().levels[0].texture.project(np.zeros(5)))
    add("texture instance b 'x'", lambda: model().levels[0].texture.instance(["x"]))
    add("appearance instance a too long", lambda: model().levels[0].appearance.instance(np.ones(999)))
    add("appearance project wrong sizes", lambda: model().levels[0].appearance.project([1.0], [2.0]))
    return c
