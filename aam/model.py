"""The Active Appearance Model: a shape model plus, per scale, a reference
frame and a shape-free texture model (and their combined appearance model).

:meth:`AAM.train` learns one from landmarked images; :meth:`AAM.fit` fits it
to an image (through :class:`aam.fitting.Fitter`); :meth:`AAM.synthesize` and
:meth:`AAM.project` go between the model's coordinates and images;
:meth:`AAM.save` writes the model file that :func:`aam.load_model` reads.

Examples
--------
>>> data = aam.load_dataset("data/synthetic/train")
>>> model = aam.AAM.train(data.images[:20], data.shapes[:20], detector=False,
...                       start_regression={"n_samples": 2})
>>> model.n_points, model.scales
(68, [0.5, 1.0])
>>> image, truth = data[0]
>>> c, b, pose = model.project(image, truth)
>>> picture, points = model.synthesize(c * 0.5, b, pose)    # halfway to the mean shape
>>> picture.dtype, points.shape
(dtype('float32'), (68, 2))
"""

from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .appearance import AppearanceModel
from .boxes import BOX_KINDS, box_relation, detector_relation, shape_in_box
from .detection import DEFAULT_DETECTOR
from .errors import AAMError, ModelFileError, ParameterError, ParameterTypeError
from .evaluation import bounding_box
from .features import FEATURES, n_channels
from .fitting.fitter import Fitter, fitter_settings
from .fitting.protocol import check_model_meta, model_file_errors
from .fitting.result import FitResult
from .geometry import as_similarity, fit_similarity, fitted_scale, similarity_scale
from .landmarks.contours import validate_contours
from .limits import MAX_FRAME_PIXELS, MAX_LEVELS
from .model_file import write_model_file
from .progress import progress as progress_bar
from .shape_model import ShapeModel
from .start_regression import StartRegressor
from .texture_model import TextureModel
from .threads import on_one_blas_thread, one_opencv_thread
from .training_passes import (START_REGRESSION, BackgroundDetections, DisplacedStarts, LevelTextures, default_jobs,
                              detector_picks, first_pass, holds_textures, learn_texture_models, regression_on_pool,
                              sampled_texture, start_options, train_start_regressor)
from .training_set import as_training_set
from .validation import (as_bool, as_choice, as_count, as_fraction, as_gray, as_image_size, as_index, as_list,
                         as_points, as_positive, check_image)
from .warp import PiecewiseAffineWarp, triangulate
from .warp.piecewise_affine import check_triangles

__all__ = ["AAM", "AAMLevel", "START_REGRESSION", "MIN_LEVEL_PIXELS"]

#: Pixels a level's reference frame needs at the least (``frame_pixels`` times its scale squared):
#: fewer cannot hold a face's texture, and the fits' 3 x 3 gradients and 2 x 2 samples need room.
MIN_LEVEL_PIXELS = 50


@dataclass
class AAMLevel:
    """One scale of an AAM.

    Attributes
    ----------
    scale : float
        Resolution relative to the finest level (1.0).
    warp : PiecewiseAffineWarp
        Reference frame: the mean shape drawn at this resolution.
    texture : TextureModel
    appearance : AppearanceModel
    reference_pose : (4,) ndarray
        Similarity from the shape model's frame to the reference frame.
    """

    scale: float
    warp: PiecewiseAffineWarp
    texture: TextureModel
    appearance: AppearanceModel
    reference_pose: np.ndarray

    def __post_init__(self):
        self.scale = as_fraction(self.scale, "scale")
        for name, value, kind in (("warp", self.warp, PiecewiseAffineWarp), ("texture", self.texture, TextureModel),
                                  ("appearance", self.appearance, AppearanceModel)):
            if not isinstance(value, kind):
                raise ParameterTypeError(f"{name}: expected an aam {kind.__name__}, got {type(value).__name__}")
        self.reference_pose = as_similarity(self.reference_pose, "reference_pose")
        if not similarity_scale(self.reference_pose) > 0:
            raise ParameterError(f"reference_pose: of zero scale ({self.reference_pose.tolist()})")
        if self.texture.texture_shape[0] != self.warp.n_pixels:
            raise ParameterError(f"texture: {self.texture.texture_shape[0]} pixels; the reference frame has "
                                 f"{self.warp.n_pixels}")
        if len(self.appearance.texture_sigmas) != self.texture.n_modes:
            raise ParameterError(f"appearance: {len(self.appearance.texture_sigmas)} texture coordinates; the "
                                 f"texture model has {self.texture.n_modes} modes")

    @property
    def reference_scale(self) -> float:
        """The scale of the similarity from the shape model's frame to this level's frame."""
        return similarity_scale(self.reference_pose)


def _shape_scale(model_mean, points):
    return similarity_scale(fit_similarity(model_mean, points))


class AAM:
    """Active Appearance Model.

    Build one with :meth:`train`; load one with :func:`load_model`.

    Attributes
    ----------
    shape_model : ShapeModel
    levels : list of AAMLevel
        Coarsest first.
    features : str
        The dense image feature the textures are built on.
    meta : dict
        Training summary (number of images, time, ...).
    start_regressor : StartRegressor or None
        The learnt start (:mod:`aam.start_regression`); None for a model
        trained without it or written before it existed.
    loaded_from : tuple or None
        The :func:`aam.files.file_identity` of the file :func:`aam.load_model` read it from; None
        for a model made here.
    """

    kind = "AAM"

    def __init__(self, shape_model: ShapeModel, levels, features: str = "igo", meta: dict | None = None,
                 start_regressor: StartRegressor | None = None):
        if not isinstance(shape_model, ShapeModel):
            raise ParameterTypeError(f"shape_model: expected an aam.ShapeModel, got {type(shape_model).__name__}")
        self.shape_model = shape_model
        if not isinstance(levels, (list, tuple)):
            raise ParameterTypeError(f"levels: expected a list of AAMLevel, got {type(levels).__name__}")
        self.levels = list(levels)
        self.features = as_choice(features, FEATURES, "features")
        self.meta = check_model_meta(meta)
        if start_regressor is not None and not isinstance(start_regressor, StartRegressor):
            raise ParameterTypeError(f"start_regressor: expected a StartRegressor, got {type(start_regressor).__name__}")
        self.start_regressor = start_regressor
        self.loaded_from = None
        self._check_levels()
        self._fitters = {}        # the fitters built by fitter(), by their checked settings
        self._asked = {}          # and by the arguments that asked for them

    def _check_levels(self):
        """The levels agree with each other, the shape model, the features and the start regression."""
        sm, levels = self.shape_model, self.levels
        if not 1 <= len(levels) <= MAX_LEVELS:
            raise ParameterError(f"levels: expected 1 to {MAX_LEVELS} (aam.limits.MAX_LEVELS), got {len(levels)}")
        channels = n_channels(self.features)
        for i, lv in enumerate(levels):
            name = f"level {i}"
            if not isinstance(lv, AAMLevel):
                raise ParameterTypeError(f"{name}: expected an AAMLevel, got {type(lv).__name__}")
            if i and not lv.scale > levels[i - 1].scale:
                raise ParameterError(f"{name}: scale {lv.scale} after {levels[i - 1].scale}; expected increasing scales")
            if lv.warp.n_points != sm.n_points or not np.array_equal(lv.warp.triangles, levels[0].warp.triangles):
                raise ParameterError(f"{name}: its frame is not of the shape model's {sm.n_points} points and the "
                                     f"triangles of level 0")
            expected = (lv.warp.n_pixels,) if channels == 1 else (lv.warp.n_pixels, channels)
            if lv.texture.texture_shape != expected:
                raise ParameterError(f"{name}: textures of shape {lv.texture.texture_shape}; {self.features!r} on "
                                     f"its frame gives {expected}")
            if len(lv.appearance.shape_sigmas) != sm.n_modes:
                raise ParameterError(f"{name}: appearance model of {len(lv.appearance.shape_sigmas)} shape "
                                     f"coordinates; the shape model has {sm.n_modes} modes")
            frame_scale = fitted_scale(sm.mean, lv.warp.reference_shape)
            if not abs(lv.reference_scale - frame_scale) <= 1e-6 * frame_scale:
                raise ParameterError(f"{name}: reference pose of scale {lv.reference_scale}; its frame holds the "
                                     f"mean at {frame_scale}")
        if self.start_regressor is not None:
            self.start_regressor.check(levels[0].texture.pca.mean.size, sm.n_points, sm.n_modes)

    # -- training ---------------------------------------------------------
    @classmethod
    @on_one_blas_thread          # faster, and the same model whatever the number of cores (aam.threads)
    def train(cls, images, shapes=None, *, scales=(0.5, 1.0), frame_pixels: float = 2500,
              n_shape_modes: int | None = None, shape_variance: float = 0.98, n_texture_modes: int | None = None,
              texture_variance: float = 0.98, max_texture_modes: int | None = 150, appearance_variance: float = 0.98,
              triangles: ArrayLike | None = None, contours=None, features: str = "igo", detector: bool = True,
              start_regression: bool | dict = True, progress: bool = False, jobs: int | None = None, client=None
              ) -> AAM:
        """Train an AAM from images and their landmarks.

        Parameters
        ----------
        images : sequence of ndarray, or a folder, an aam.Dataset, or (image, points) pairs
            As OpenCV loads them (gray or BGR, uint8 or float); without `shapes`, a training set
            :func:`aam.training_set.as_training_set` takes (a folder's contours are then the default),
            its images read on each pass that needs them, never all held.
        shapes : sequence of (N, 2) array_like, optional
            Landmarks of each image, in pixels.
        scales : sequence of float
            Resolutions of the levels relative to the finest.
        frame_pixels : int
            Number of pixels in the reference frame of the finest level. The
            defaults give a coarse level of ~600 pixels, where the start
            regression and the search over starts run, and a finest level of
            ~2,500. A third level of 10,000 pixels (``scales=(0.25, 0.5,
            1)``, ``frame_pixels=10000``) took 40% of a fit's time and
            changed its error by 1% (cross-validation inside the IMM and
            LFPW training sets: aic 0.0403 vs 0.0404, 0.0405 vs 0.0409).
        n_shape_modes, shape_variance, n_texture_modes, texture_variance, appearance_variance
            How many modes each PCA keeps (a count overrides the variance fraction).
        max_texture_modes : int
            Cap on the texture modes kept per level.
        triangles : (T, 3) array_like, optional
            Triangulation of the landmarks; Delaunay of the mean if omitted.
        contours : list of (indices, closed), optional
            Stored with the model, for drawing and profile search.
        features : {"igo", "intensity"}
            What the textures are built on (see :mod:`aam.features`). Image
            gradient orientations by default: on 300-W LFPW they bring the
            mean error from 0.065 (intensities) to 0.038; on IMM's uniform
            studio images intensities are slightly better (0.032 vs 0.035).
        detector : bool
            Run the Haar face detector on the training images and learn how
            its boxes relate to the landmarks (for ``box_kind="detector"``).
        start_regression : bool or dict
            Learn the start regression (:mod:`aam.start_regression`) that
            takes a box start to the fit's capture range; a dict overrides
            entries of :data:`START_REGRESSION` (``n_stages``, ``n_samples``
            displaced starts per image, ``ridge``, ``perturbation`` in units
            of the evaluation protocol's box noise, ``rotation`` in degrees,
            ``n_shape``, ``seed``). False: none, fits use the 45-start search.
        progress : bool
            Show a progress bar.
        jobs : int, optional
            Cores for the work: 1 one thread here (one core); below
            :data:`aam.training_passes.REGRESSION_POOL_JOBS` (3), threads of this process, on what it
            holds (the images, the views and textures; the detector on a thread of its own, the level
            PCAs and the start regression's batches); from it, processes for the per-image work
            (textures, detector box, displaced starts' views, :func:`aam.batch.map_model`); 0 is one
            per core. By default one per core up to 2, threads of this process
            (:func:`aam.training_passes.default_jobs`). The model is the same whatever `jobs`.
        client : dask.distributed.Client, optional
            Do the per-image work on this Dask cluster instead.

        Returns
        -------
        AAM

        Raises
        ------
        ParameterTypeError, ParameterError
            For an option of the wrong type or value, or past a limit (:mod:`aam.limits`), before any work.
        ShapeError
            For landmarks that are not ``(N, 2)`` point sets of one N, or shapes (textures) that do not
            vary beyond their pose (:data:`aam.pca.NO_VARIATION`): there is nothing to model.
        """
        start = time.perf_counter()
        data = as_training_set(images, shapes, min_points=3)
        shapes = data.shapes
        contours = data.contours if contours is None else contours
        n = len(shapes[0])
        scales = sorted(as_fraction(s, "scales") for s in as_list(scales, "scales"))
        if not 1 <= len(scales) <= MAX_LEVELS or len(set(scales)) != len(scales):
            raise ParameterError(f"scales: expected 1 to {MAX_LEVELS} distinct scales (aam.limits.MAX_LEVELS), "
                                 f"got {scales}")
        frame_pixels = as_positive(frame_pixels, "frame_pixels", MAX_FRAME_PIXELS, "aam.limits.MAX_FRAME_PIXELS")
        if frame_pixels * scales[0] ** 2 < MIN_LEVEL_PIXELS:
            raise ParameterError(f"frame_pixels: {frame_pixels:g} at scale {scales[0]} gives the coarsest level "
                                 f"{frame_pixels * scales[0] ** 2:.0f} pixels; it needs {MIN_LEVEL_PIXELS}")
        counts = {}
        for name, value in (("n_shape_modes", n_shape_modes), ("n_texture_modes", n_texture_modes),
                            ("max_texture_modes", max_texture_modes)):
            counts[name] = None if value is None else as_count(value, name)
        shape_variance = as_fraction(shape_variance, "shape_variance")
        texture_variance = as_fraction(texture_variance, "texture_variance")
        appearance_variance = as_fraction(appearance_variance, "appearance_variance")
        tris = None if triangles is None else check_triangles(triangles, n)
        contours = None if contours is None else validate_contours(contours, n)
        features = as_choice(features, FEATURES, "features")
        detector, progress = as_bool(detector, "detector"), as_bool(progress, "progress")
        options = start_options(start_regression)
        # (as aam.batch.n_jobs, which only a pool imports: 0 is one per core, then threads or processes)
        jobs = default_jobs() if jobs is None else as_count(jobs, "jobs", maximum=1024) or os.cpu_count() or 1
        shape_model = ShapeModel.train(shapes, n_modes=counts["n_shape_modes"], variance=shape_variance,
                                       contours=contours)
        mean = shape_model.mean
        tris = triangulate(mean) if tris is None else tris
        c_train = np.array([shape_model.project(s)[0] for s in shapes])
        sizes = [_shape_scale(mean, s) for s in shapes]

        warps = [PiecewiseAffineWarp.from_shape(mean, n_pixels=frame_pixels * scale ** 2, triangles=tris)
                 for scale in scales]
        landmark_relation = box_relation(mean, shapes, [bounding_box(s) for s in shapes])
        starts = DisplacedStarts(mean, shapes, landmark_relation, options) if options else None
        ref_poses = [fit_similarity(mean, warp.reference_shape) for warp in warps]
        held = holds_textures(len(shapes), warps, features)   # else the texture PCAs in batches, and a pass to project
        n_samples, n_stages = (options["n_samples"], options["n_stages"]) if options else (0, 0)
        picks = detector_picks(len(shapes)) if detector else []      # the images of the detector relation
        n_work = (len(scales) * len(shapes) * (1 if held else 2) + n_samples * (n_stages + 1) * len(shapes)
                  + len(picks))
        bar = progress_bar(total=n_work, desc="training AAM", enabled=progress)
        here = not regression_on_pool(jobs, client)
        with contextlib.ExitStack() as cleanup:
            if here:
                # the work is on `jobs` threads of this process: OpenCV's own threads (the detector's network)
                # would only fight them for the cores, or take a core one job was not given
                cleanup.enter_context(one_opencv_thread())
            # the detector on a thread of its own is a second core's work: with one job it is the images' own
            spare = here and jobs > 1
            background = BackgroundDetections(data, picks) if detector and spare else None
            if background is not None:
                cleanup.callback(background.stop)      # (a training that failed: the detector's pass ends too)
            context = (warps, [float(np.hypot(p[0], p[1])) for p in ref_poses], features,
                       frozenset(int(i) for i in picks) if background is None else frozenset())   # (or on the pool)
            texture_options = {"n_modes": counts["n_texture_modes"], "variance": texture_variance,
                               "max_modes": counts["max_texture_modes"]}
            textures = [LevelTextures(held, texture_options) for _ in scales]
            view_context = ((similarity_scale(ref_poses[0]), similarity_scale(ref_poses[-1])), mean, features)
            found, placed, views = first_pass(data, sizes, context, textures, starts, n_samples, view_context,
                                               jobs, client, bar.update, busy=background is not None)
            learnt = learn_texture_models(textures, held, data, sizes, context, jobs, client, bar.update)
            del textures

            def level(i):
                texture, b_train = learnt[i].result()       # (the finer levels' perhaps still on their threads)
                appearance = AppearanceModel.train(c_train, b_train, shape_model.sigmas, texture.sigmas,
                                                   variance=appearance_variance)
                return AAMLevel(scales[i], warps[i], texture, appearance, ref_poses[i])

            levels = [level(0)]
            regressor = None
            if options:                  # on the coarsest level: the finer ones' PCAs go on beside it
                regressor = train_start_regressor(levels, shape_model, view_context, data, shapes, starts, views,
                                                   placed, options, bar.update, jobs, client)
            levels += [level(i) for i in range(1, len(scales))]
            if background is not None:
                found = background.result()
                bar.update(len(picks))
            else:
                found = [found[i] for i in picks]
        detected = detector_relation(mean, None, [shapes[i] for i in picks], found=found) if detector else None
        bar.close()
        meta = {
            "n_training_images": len(shapes),
            "training_seconds": round(time.perf_counter() - start, 3),
            "mean_training_scale": float(np.median(sizes)),
            "box_init": {"landmarks": landmark_relation,
                         "detector": detected,
                         "detector_name": DEFAULT_DETECTOR if detector else None},
        }
        return cls(shape_model, levels, features, meta, regressor)

    # -- properties -------------------------------------------------------
    @property
    def n_points(self) -> int:
        return self.shape_model.n_points

    @property
    def scales(self) -> list[float]:
        return [lv.scale for lv in self.levels]

    @property
    def contours(self) -> list:
        return self.shape_model.contours

    def __repr__(self):
        finest = self.levels[-1]
        return (f"AAM(n_points={self.n_points}, shape_modes={self.shape_model.n_modes}, "
                f"scales={self.scales}, texture_modes={[lv.texture.n_modes for lv in self.levels]}, "
                f"frame={finest.warp.frame_size}, pixels={finest.warp.n_pixels}, features={self.features!r})")

    # -- fitting ----------------------------------------------------------
    def shape_from_box(self, box: ArrayLike, kind: str = "landmarks") -> np.ndarray:
        """The mean shape placed in a box ``(x, y, w, h)`` as training learnt it (:mod:`aam.boxes`).

        Parameters
        ----------
        box : (4,) array_like
        kind : {"landmarks", "detector"}
            Whether `box` is a landmark bounding box or a face detector's box.
        """
        if kind != "landmarks":
            as_choice(kind, BOX_KINDS, "kind")
        relations = self.meta.get("box_init", {})
        if relations.get(kind) is None:
            raise ParameterError(f"box: the model has no {kind!r} box relation"
                                 + (" (no detections were found at training)" if kind == "detector" else ""))
        return shape_in_box(self.shape_model.mean, box, relations[kind])

    def fitter(self, *, method: str = "aic", prior: bool = True, n_shape=None, n_appearance=None,
               levels=None, prior_weight=None) -> Fitter:
        """The :class:`~aam.fitting.Fitter` of these settings, built once and kept by the model.

        See :class:`aam.fitting.Fitter` for the parameters.
        """
        # arguments of plain types (where equal means equally valid: True == 1, but a bool is no count)
        # that asked for a fitter before are answered without the checks
        simple = (type(method) is str and type(prior) is bool and (n_shape is None or type(n_shape) is int)
                  and (n_appearance is None or type(n_appearance) is int) and (levels is None or type(levels) is int)
                  and (prior_weight is None or type(prior_weight) in (int, float)))
        asked = (method, prior, n_shape, n_appearance, levels, prior_weight)
        if simple:
            fitter = self._asked.get(asked)
            if fitter is not None:
                return fitter
        settings = fitter_settings(self, method, prior, n_shape, n_appearance, levels, prior_weight)
        if settings not in self._fitters:
            self._fitters[settings] = Fitter(self, **settings._asdict())
        fitter = self._fitters[settings]
        if simple:
            self._asked[asked] = fitter
        return fitter

    def fit(self, image: np.ndarray, *, box=None, initial_shape=None, method: str = "aic", criteria=None,
            prior: bool = True, n_shape=None, n_appearance=None, n_starts: int | None = None,
            regress: bool | None = None, keep_history: bool = True, n_finalists: int | None = None,
            start_scales=None, prior_weight=None) -> FitResult:
        """Fit the model to an image, coarse to fine.

        Parameters
        ----------
        image : ndarray
            Gray or BGR, as OpenCV loads it.
        box : (x, y, w, h), optional
            Landmark-box-like face box; the mean shape is placed in it as
            training learnt.
        initial_shape : (N, 2) array_like, optional
            Start from these landmarks instead.
        method : {"poic", "sic", "aic"}
            Project-out, simultaneous or alternating inverse compositional.
        criteria : (type, max_iter, eps), optional
            OpenCV-style termination per level; `eps` in reference-frame
            pixels of mean landmark motion. Default ``(COUNT|EPS, 30, 0.2)``.
        prior : bool
            Use the shape prior (and appearance prior for sic/aic).
        prior_weight : float, optional
            The shape prior's weight, a factor on the residual noise
            variance: by default the model's own for `method`, else 12 (see
            :class:`aam.fitting.Fitter`).
        n_shape, n_appearance : int or sequence of int, optional
            At most this many shape / appearance modes are used, for every
            level or per level (coarse to fine). By default the coarsest
            level (start regression and search) fits pose and 3 shape modes
            with 5 appearance modes (aic, sic) or 30 (poic), the others 15
            shape and 30 appearance modes.
        n_starts : int, optional
            Starts tried together at the coarsest level (the given one and
            its neighbours in shift, scale and the first shape mode, see
            :func:`aam.fitting.start_offsets`); the best third by texture
            residual is kept every few iterations and the best goes on to
            the finer levels. By default, after the start regression, 5 for
            aic and sic and 1 for poic; 45 without it (see
            :data:`aam.fitting.fitter.REGRESSED_STARTS`).
        regress : bool, optional
            Move the start with the model's start regression
            (:mod:`aam.start_regression`) before fitting. By default, when
            the model has one (models trained before it existed do not).
        keep_history : bool
            Record the landmarks after every iteration.
        n_finalists : int, optional
            Hypotheses of the coarsest level fitted on the finer levels, the
            fit being the one with the least residual on the finest.
        start_scales : float or sequence of float, optional
            Scales of the start, each regressed and searched on its own at
            the coarsest level; by default from a box, for aic and sic, the
            box 15% smaller and the box 15% larger
            (:data:`aam.fitting.fitter.BOX_START_SCALES`).

        Returns
        -------
        FitResult

        Raises
        ------
        FitError
            When less than a quarter of the start lies on the image; see :meth:`aam.fitting.Fitter.fit`.
        """
        return self.fitter(method=method, prior=prior, n_shape=n_shape, n_appearance=n_appearance,
                           prior_weight=prior_weight).fit(
            image, box=box, initial_shape=initial_shape, criteria=criteria, n_starts=n_starts, regress=regress,
            keep_history=keep_history, n_finalists=n_finalists, start_scales=start_scales)

    # -- analysis / synthesis ---------------------------------------------
    def default_pose(self, image_size: tuple[int, int] | None = None) -> tuple[np.ndarray, tuple[int, int]]:
        """A pose putting the mean at the median training size, centred in `image_size` ``(width, height)``."""
        scale = self.meta.get("mean_training_scale", 100.0)
        mean = self.shape_model.mean
        if image_size is None:
            extent = (mean.max(axis=0) - mean.min(axis=0)) * scale
            image_size = tuple(int(np.ceil(v * 1.2)) + 4 for v in extent)
        image_size = as_image_size(image_size)
        centre = (np.asarray(image_size, dtype=np.float64) - 1) / 2
        return np.array([scale, 0.0, centre[0], centre[1]]), tuple(int(v) for v in image_size)

    def synthesize(self, c: ArrayLike = (), b: ArrayLike = (), pose: ArrayLike | None = None, *,
                   image: np.ndarray | None = None, image_size: tuple[int, int] | None = None,
                   level: int = -1) -> tuple[np.ndarray, np.ndarray]:
        """Render a model instance: the texture `b` on the mean, deformed to shape `c`.

        Parameters
        ----------
        c : (Ks,) array_like
            Shape coordinates (sigma units).
        b : (Kt,) array_like
            Texture coordinates (sigma units) of `level`'s texture model.
        pose : (4,) array_like, optional
            Similarity from the model frame to the image; by default the
            median training size, centred.
        image : ndarray, optional
            Background to draw into; a black float32 image otherwise.
        image_size : (width, height), optional
        level : int
            Which level's texture model and frame to use (finest by default).

        Returns
        -------
        image : ndarray
            float32 gray levels (or `image`'s dtype).
        points : (N, 2) ndarray
            The instance's landmarks in the image.
        """
        lv = self.levels[as_index(level, len(self.levels), "level")]
        if image is not None:
            check_image(image)
        if image_size is not None:
            image_size = as_image_size(image_size)
        if pose is None:
            pose, default_size = self.default_pose(image_size)
            image_size = image_size or default_size
        points = self.shape_model.instance(c, pose)
        texture = lv.texture.to_intensity(lv.texture.instance(b)).astype(np.float32)
        if image_size is None and image is None:
            image_size = (np.ceil(max(points[:, 0].max(), 0.0)) + 3, np.ceil(max(points[:, 1].max(), 0.0)) + 3)
        out, _ = lv.warp.render(texture, points, image=image, image_size=image_size)
        return out, points

    def sample(self, image: np.ndarray, points: ArrayLike, *, level: int = -1) -> np.ndarray:
        """The raw shape-free texture of `image` at `points` on `level`'s frame."""
        lv = self.levels[as_index(level, len(self.levels), "level")]
        points = as_points(points, n_points=self.n_points)
        gray = as_gray(image)
        size = _shape_scale(self.shape_model.mean, points)
        return sampled_texture(lv.warp, gray, points, lv.reference_scale / size, self.features)

    def project(self, image: np.ndarray, points: ArrayLike, *,
                level: int = -1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Model coordinates of a landmarked image.

        Returns
        -------
        c : (Ks,) ndarray
            Shape coordinates (sigma units).
        b : (Kt,) ndarray
            Texture coordinates (sigma units) on `level`.
        pose : (4,) ndarray
        """
        level = as_index(level, len(self.levels), "level")
        check_image(image)
        c, pose = self.shape_model.project(points)
        b = self.levels[level].texture.project(self.sample(image, points, level=level))
        return c, b, pose

    # -- files ------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> None:
        """Write the model to `path` (``.npz``, no pickle); see :mod:`aam.model_file`."""
        arrays = dict(self.shape_model.to_arrays("shape_"))
        arrays["triangles"] = self.levels[0].warp.triangles
        levels_meta = []
        for i, lv in enumerate(self.levels):
            p = f"level{i}_"
            arrays[f"{p}reference_shape"] = lv.warp.reference_shape
            arrays[f"{p}reference_pose"] = lv.reference_pose
            arrays.update(lv.texture.to_arrays(f"{p}texture_"))
            arrays.update(lv.appearance.to_arrays(f"{p}appearance_"))
            levels_meta.append({"scale": lv.scale, "frame_size": list(lv.warp.frame_size),
                                "texture_shape": list(lv.texture.texture_shape)})
        meta = {
            "n_points": self.n_points,
            "features": self.features,
            "levels": levels_meta,
            "contours": [[list(idx), closed] for idx, closed in self.contours],
            "training": self.meta,
        }
        if self.start_regressor is not None:
            arrays.update(self.start_regressor.to_arrays("start_"))
            meta["start_regression"] = {"n_stages": self.start_regressor.n_stages,
                                        "n_shape": self.start_regressor.n_shape}
        write_model_file(path, self.kind, meta, arrays)

    @classmethod
    def from_model_file(cls, path: str, meta: dict, arrays: dict) -> AAM:
        """The model held by a model file's `meta` and `arrays` (:func:`aam.model_file.read_model_file`),
        checked completely (every array finite and of its size, the levels consistent, the box relations
        and thresholds well formed) before anything is built on it; `path` names the file in errors.

        Raises
        ------
        ModelFileError
            Naming `path` and what is wrong.
        """
        with model_file_errors(path, "AAM"):
            n_points = as_count(meta["n_points"], "n_points")
            contours = meta.get("contours", [])
            shape_model = ShapeModel.from_arrays(arrays, "shape_", contours)
            if shape_model.n_points != n_points:
                raise ModelFileError(f"{path}: shape model does not have {n_points} points")
            triangles = arrays["triangles"]
            features = as_choice(meta["features"], FEATURES, "features")
            levels_meta = meta["levels"]
            if not isinstance(levels_meta, list):
                raise ModelFileError(f"{path}: levels: expected a list, got {type(levels_meta).__name__}")
            if not 1 <= len(levels_meta) <= MAX_LEVELS:      # before any frame is made
                raise ModelFileError(f"{path}: {len(levels_meta)} levels; expected 1 to {MAX_LEVELS} "
                                     f"(aam.limits.MAX_LEVELS)")
            levels = []
            for i, lm in enumerate(levels_meta):
                p = f"level{i}_"
                try:
                    reference = as_points(arrays[f"{p}reference_shape"], n_points, "reference_shape")
                    warp = PiecewiseAffineWarp(reference, triangles, lm["frame_size"])
                    texture = TextureModel.from_arrays(arrays, f"{p}texture_", lm["texture_shape"])
                    appearance = AppearanceModel.from_arrays(arrays, f"{p}appearance_")
                    levels.append(AAMLevel(lm["scale"], warp, texture, appearance, arrays[f"{p}reference_pose"]))
                except AAMError as exc:
                    raise ModelFileError(f"{path}: level {i}: {exc}") from None
            regressor = None
            start = meta.get("start_regression")            # absent in files written before it existed
            if start is not None:
                n_shape = as_count(start["n_shape"], "start regression: n_shape")
                if n_shape > shape_model.n_modes:
                    raise ModelFileError(f"{path}: start regression uses {n_shape} shape modes; "
                                         f"the model has {shape_model.n_modes}")
                regressor = StartRegressor.from_arrays(arrays, "start_", start["n_stages"], n_shape,
                                                       levels[0].texture.pca.mean.size, n_points, path)
            return cls(shape_model, levels, features, meta.get("training", {}), regressor)
