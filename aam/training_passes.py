"""The passes of an AAM's training over its images (:meth:`aam.AAM.train` is what calls them).

The first pass samples each image's textures on every level, finds its face
with the detector (on :data:`DETECTOR_IMAGES` of them) and makes its displaced
starts' views; the texture models follow (the textures held, or learnt in
batches and made again to be projected; held, the finer levels' on threads of
their own beside the start regression); each stage of the start regression is
one more pass. Only the landmarks, each start's coordinates and what fits in
:data:`HELD_TEXTURE_BYTES` and :data:`HELD_VIEW_BYTES` are held. The work runs
here, on a few threads of this process (:func:`aam.threads.map_on_threads`,
below :data:`REGRESSION_POOL_JOBS` jobs), on a process pool or on a Dask
cluster (:func:`aam.training_set.map_in_order`), with the same results.
"""

from __future__ import annotations

import functools
import itertools
import os
import threading
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np

from .detection import DEFAULT_DETECTOR, detect_face_of
from .errors import ParameterError, ParameterTypeError, ShapeError
from .evaluation import bounding_box
from .features import compute_features, downscale, n_channels
from .fitting.algorithms import LevelData
from .fitting.views import start_views
from .landmarks.dataset import evenly_spread
from .start_regression import MAX_SAMPLES, MAX_STAGES, StartRegressor, stage_features
from .texture_model import TextureAccumulator, TextureModel
from .threads import map_on_threads
from .training_set import map_in_order
from .validation import as_count, as_gray, as_number, gray_channel

__all__ = ["START_REGRESSION", "start_options", "DisplacedStarts", "training_items", "LevelTextures", "first_pass",
           "learn_texture_models", "train_start_regressor", "holds_textures", "sampled_texture", "HELD_TEXTURE_BYTES",
           "TEXTURE_BATCH", "HELD_VIEW_BYTES", "BackgroundDetections", "DETECTOR_IMAGES", "detector_picks",
           "REGRESSION_POOL_JOBS", "regression_on_pool", "threads_here", "default_jobs"]


def holds_textures(n_images: int, warps, features: str) -> bool:
    """Whether the training textures of `n_images` on every level of `warps` fit in :data:`HELD_TEXTURE_BYTES`
    (their PCAs then exact), else they are learnt in batches."""
    return n_images * sum(w.n_pixels for w in warps) * n_channels(features) * 8 <= HELD_TEXTURE_BYTES


#: Defaults of the start regression (``AAM.train(start_regression=...)``).
#: Starts are displaced like the evaluation protocol's boxes (log-normal scale,
#: sigma 0.1; normal shift, sigma 0.05 of the box), times `perturbation`, and
#: turned by a normal angle of `rotation` degrees. Cross-validation inside the
#: training sets (mean error from protocol boxes; share of fits within 0.04
#: from starts 0.2 / 0.3 face sizes off), aic with its 5 starts | poic:
#:   perturbation 1.5: IMM 0.0274, 0.83 / 0.21 | 0.0292, 0.68 / 0.10;
#:                     LFPW 0.0350, 0.64 / 0.08 | 0.0472, 0.30 / 0.00
#:   perturbation 2.0: IMM 0.0274, 0.86 / 0.33 | 0.0290, 0.75 / 0.19;
#:                     LFPW 0.0360, 0.70 / 0.15 | 0.0491, 0.37 / 0.02
#:   perturbation 2.5: IMM 0.0274, 0.91 / 0.52 | 0.0307, 0.78 / 0.33;
#:                     LFPW 0.0366, 0.72 / 0.19 | 0.0531, 0.45 / 0.04
#: 2.0 gives up a little on boxes like the protocol's for much on worse ones.
START_REGRESSION = {"n_stages": 3, "n_samples": 20, "ridge": 3.0, "perturbation": 2.0, "rotation": 5.0,
                    "n_shape": 3, "seed": 0}


def start_options(value):
    """The start regression's options from ``True`` / ``False`` / a dict of overrides, checked; None if off."""
    if value is False or value is None:
        return None
    options = dict(START_REGRESSION)
    if value is not True:
        if not isinstance(value, dict):
            raise ParameterTypeError(f"start_regression: expected True, False or a dict, got {value!r}")
        unknown = set(value) - set(options)
        if unknown:
            raise ParameterError(f"start_regression: unknown option(s) {', '.join(sorted(map(str, unknown)))}; "
                                 f"known: {', '.join(options)}")
        options.update(value)
    for key in ("n_stages", "n_samples"):
        options[key] = as_count(options[key], f"start_regression: {key}")
        if options[key] < 1:
            raise ParameterError(f"start_regression: {key} must be >= 1, got {options[key]!r}")
    as_count(options["n_stages"], "start_regression: n_stages", 1, MAX_STAGES, "aam.start_regression.MAX_STAGES")
    as_count(options["n_samples"], "start_regression: n_samples", 1, MAX_SAMPLES, "aam.start_regression.MAX_SAMPLES")
    options["n_shape"] = as_count(options["n_shape"], "start_regression: n_shape")
    for key in ("ridge", "perturbation", "rotation"):
        options[key] = as_number(options[key], f"start_regression: {key}", 0.0)
    if not isinstance(options["seed"], np.random.Generator):
        options["seed"] = as_count(options["seed"], "start_regression: seed")
    return options


#: Workers from which the start regression's passes go to the pool too. There each image's views are
#: made again on every pass (no worker holds them), half as much work again as here, where the first
#: views are held: on 2 cores, LFPW's 805 images trained in 33.0 s that way with 2 jobs, against
#: 28.3 s in one process (quiet machine, the same model).
REGRESSION_POOL_JOBS = 3


def default_jobs() -> int:
    """``AAM.train``'s `jobs` when none is given: one per core, up to ``REGRESSION_POOL_JOBS - 1`` (threads
    of this process; a pool only when asked for). On 2 cores, LFPW's trainset trained 1.70-1.87x
    faster on two than on one (``benchmarks/train_speed.py --jobs 2``).

    >>> default_jobs() == min(os.cpu_count() or 1, REGRESSION_POOL_JOBS - 1)
    True
    """
    return min(os.cpu_count() or 1, REGRESSION_POOL_JOBS - 1)


def threads_here(jobs: int, client=None) -> int:
    """Threads of this process for the training's work on what it holds (each level's PCA, the start
    regression when not on the pool): `jobs` (0: one per core), one when a cluster does the work."""
    return 1 if client is not None else jobs or os.cpu_count() or 1


def regression_on_pool(jobs: int, client=None) -> bool:
    """Whether the start regression's passes run on the pool (:data:`REGRESSION_POOL_JOBS`) or the cluster."""
    return client is not None or jobs >= REGRESSION_POOL_JOBS


def first_pass(data, sizes, context, textures, starts, n_samples, view_context, jobs, client, update, busy=0):
    """The first pass over the training images: each one's textures (into `textures`, each level's
    :class:`LevelTextures`) and detector box (the images ``context[3]`` names), and its displaced starts' views.
    Returns the boxes found, each view's offset and f ``(S, 4)``, and the views held (the first ones,
    up to HELD_VIEW_BYTES). Below :data:`REGRESSION_POOL_JOBS` (and with no cluster), the images are worked
    on `jobs` threads of this process (:func:`threads_here`) less the `busy` ones (a
    :class:`BackgroundDetections`'), views and all; else on the pool, where the views are made again
    on each pass of the regression."""
    found, placed = [], np.zeros((len(data) * n_samples, 4))
    views, held_bytes = [], 0
    if regression_on_pool(jobs, client):
        results = (value + ([],) for _, value in map_in_order(_training_work, training_items(data, sizes), context,
                                                                jobs, client))
    else:
        start_lists = iter(starts) if starts is not None else itertools.repeat([])
        results = map_on_threads(functools.partial(_image_work, context, view_context),
                                 ((item, next(start_lists)) for item in training_items(data, sizes)),
                                 max(1, threads_here(jobs, client) - busy))
    detect = context[3]
    for i, (image_textures, box, made) in enumerate(results):
        for level_textures, t in zip(textures, image_textures):
            level_textures.add(t)
        found.append(box)
        for k, (view, placed[k, :2], placed[k, 2:]) in enumerate(made, i * n_samples):
            held_bytes += view.nbytes
            if held_bytes <= HELD_VIEW_BYTES and len(views) == k:
                views.append(view)
        update(len(textures) + n_samples + (i in detect))
    return found, placed, views


def _image_work(context, view_context, item):
    """One training image's work in this process: :func:`_training_work`'s, and its displaced starts' views
    ``(view, offset, f)`` (each made as a fit from that start makes it)."""
    item, image_starts = item
    image_textures, box = _training_work(context, item)
    gray = gray_channel(item[1]) if image_starts else None     # (checked by the work): a fit's views
    return image_textures, box, _start_views(gray, image_starts, view_context) if image_starts else []


class BackgroundDetections:
    """The detector's box of each face of the training images `picks` names, found on a thread of its own
    pass over the images while the training goes on (OpenCV's network and reading runs without the
    GIL, the rest of the training mostly in compiled code and BLAS).

    :meth:`result` waits for the boxes (and raises what the detector raised); :meth:`stop` ends the pass
    early (a training that failed)."""

    def __init__(self, data, picks):
        self._stopped = threading.Event()
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="aam-detector")
        self._future = self._pool.submit(self._detect_all, data, frozenset(int(i) for i in picks))
        self._pool.shutdown(wait=False)

    def _detect_all(self, data, picks):
        found = []
        for i, (image, shape) in enumerate(zip(data.images(), data.shapes)):
            if self._stopped.is_set():
                return None
            if i in picks:
                found.append(detect_face_of(image, bounding_box(shape), detector=DEFAULT_DETECTOR))
            if len(found) == len(picks):
                break
        return found

    def result(self) -> list:
        return self._future.result()

    def stop(self) -> None:
        self._stopped.set()


#: The detector's relation to the landmarks (:func:`aam.boxes.detector_relation`, three medians) is learnt
#: on at most this many training images, evenly spread (:func:`aam.landmarks.dataset.evenly_spread`). On LFPW's
#: trainset, 300 images give its scale within 0.2 % and its offsets within 0.4 % of the box of all 805's
#: (standard deviations over random subsets), far inside a detector box's own spread; the detector, 11 ms
#: of CPU a 320-pixel image, a third of a training's, then costs at most 3.5 s whatever the set's size.
DETECTOR_IMAGES = 300


def detector_picks(n_images: int) -> np.ndarray:
    """The indices of the training images the detector's relation is learnt on (:data:`DETECTOR_IMAGES`).

    >>> detector_picks(4).tolist(), len(detector_picks(1000))
    ([0, 1, 2, 3], 300)
    """
    return evenly_spread(n_images, DETECTOR_IMAGES)


def learn_texture_models(textures, held, data, sizes, context, jobs, client, update) -> list[Future]:
    """Each level's texture model and the training textures' coordinates `b` in it, as a future
    ``(model, b)`` a level: of the textures held, else of the textures made again in a second pass
    (their models learnt in batches). With the textures held and threads to spare, the finer levels
    are learnt on threads of their own (:func:`threads_here` less one), the coarsest here: the start
    regression, which needs only the coarsest, goes on while they are learnt (their futures then
    not yet done)."""
    threads = threads_here(jobs, client)
    if held and threads > 1 and len(textures) > 1:
        pool = ThreadPoolExecutor(min(threads - 1, len(textures) - 1), thread_name_prefix="aam-texture-pca")
        finer = [pool.submit(_held_texture_model, t) for t in textures[1:]]
        pool.shutdown(wait=False)
        return [_done(_held_texture_model(textures[0]))] + finer
    if held:
        return [_done(_held_texture_model(t)) for t in textures]
    models = [t.model() for t in textures]
    b_trains = [[] for _ in textures]
    projection = context[:3] + (frozenset(),)       # the textures again, not the detector
    if regression_on_pool(jobs, client):
        made = (value for _, value in map_in_order(_training_work, training_items(data, sizes), projection, jobs,
                                                    client))
    else:                                           # below the pool's jobs, threads here (as the first pass)
        made = map_on_threads(functools.partial(_training_work, projection), training_items(data, sizes), threads)
    for image_textures, _ in made:
        for b_train, model, t in zip(b_trains, models, image_textures):
            b_train.append(model.project(t))
        update(len(textures))
    return [_done((model, np.asarray(b))) for model, b in zip(models, b_trains)]


def _held_texture_model(textures):
    """A level's texture model of its held training textures (a :class:`LevelTextures`), and their `b`
    in it; the textures let go."""
    model = textures.model()
    b = model.project_many(np.array(textures.rows))
    textures.rows = []
    return model, b


def _done(result) -> Future:
    """A future whose result, worked out here, is `result`."""
    future = Future()
    future.set_result(result)
    return future


class DisplacedStarts:
    """For each training image, its ``n_samples`` displaced starts (the mean in a perturbed box, turned),
    the same on every pass: made as a pass needs them, :data:`STARTS_BLOCK` images at a time, never
    all held."""

    def __init__(self, mean, shapes, relation, options):
        self.mean, self.shapes, self.relation, self.options = mean, shapes, relation, options

    def __iter__(self):
        rng = np.random.default_rng(self.options["seed"])
        k, turn = float(self.options["perturbation"]), np.deg2rad(float(self.options["rotation"]))
        n = int(self.options["n_samples"])
        ratio, ox, oy = self.relation
        mx, my = self.mean[:, 0], self.mean[:, 1]
        for first in range(0, len(self.shapes), STARTS_BLOCK):
            truths = np.array(self.shapes[first:first + STARTS_BLOCK], dtype=np.float64)       # (B, N, 2)
            # per start, as perturbed_box draws them (log scale, x and y shifts) and then its turn: the
            # block's draws in one call, the same numbers as one call an image
            z = rng.standard_normal((len(truths), n, 4 if turn > 0 else 3))
            low, high = truths.min(axis=1), truths.max(axis=1)                 # each image's bounding_box
            x, y = low[:, 0, None], low[:, 1, None]
            w, h = high[:, 0, None] - low[:, 0, None], high[:, 1, None] - low[:, 1, None]
            s = np.exp(0.1 * k * z[..., 0])                                     # perturbed_box's box ...
            cx, cy = x + w / 2 + 0.05 * k * z[..., 1] * w, y + h / 2 + 0.05 * k * z[..., 2] * h
            scale = ratio * 0.5 * (s * w + s * h)                               # ... and shape_in_box in it,
            cx, cy = cx + ox * s * w, cy + oy * s * h                            # turned about its centre
            angle = turn * z[..., 3] if turn > 0 else np.zeros(z.shape[:2])
            u, v = (scale * np.cos(angle))[..., None], (scale * np.sin(angle))[..., None]
            starts = np.stack([mx * u - my * v + cx[..., None], mx * v + my * u + cy[..., None]], axis=-1)
            for image_starts in starts:                                        # (B, n, N, 2)
                yield list(image_starts)


#: Training images whose displaced starts :class:`DisplacedStarts` makes at once (64 x 20 starts of 68
#: points: 1.4 MB): one image at a time took LFPW's first pass 0.28 ms an image of Python, on the thread
#: that feeds the others.
STARTS_BLOCK = 64


def training_items(data, sizes):
    """The per-image work's items ``(index, image, shape, size)``, each image read as the pass reaches it."""
    return ((i, image, shape, size) for i, (image, shape, size) in enumerate(zip(data.images(), data.shapes, sizes)))


def _training_work(context, item):
    """One training image's work (the task :meth:`AAM.train` maps, see :func:`aam.batch.map_model`): its
    texture on each level's frame, and the detector's box of its face (or None; only on the images
    ``context[3]`` names)."""
    i, image, shape, size = item
    warps, texture_scales, features, detect = context
    gray = as_gray(image, name=f"images[{i}]")
    h, w = gray.shape
    if np.all((shape[:, 0] < 0) | (shape[:, 0] > w - 1) | (shape[:, 1] < 0) | (shape[:, 1] > h - 1)):
        raise ShapeError(f"shapes[{i}]: all points lie outside images[{i}] ({w}x{h})")
    textures = [sampled_texture(warp, gray, shape, scale / size, features)
                for warp, scale in zip(warps, texture_scales)]
    return textures, detect_face_of(image, bounding_box(shape), detector=DEFAULT_DETECTOR) if i in detect else None


class LevelTextures:
    """One level's training textures: held, for the exact PCA, when every level's fit in
    :data:`HELD_TEXTURE_BYTES`; else taken :data:`TEXTURE_BATCH` at a time into an incremental one."""

    def __init__(self, held, options):
        self.held, self.options, self.rows = held, options, []
        self.online = None if held else TextureAccumulator(**options)

    def add(self, texture):
        self.rows.append(texture)
        if not self.held and len(self.rows) == TEXTURE_BATCH:
            self.online.add(np.array(self.rows))
            self.rows = []

    def model(self):
        if self.held:
            return TextureModel.train(np.array(self.rows), **self.options)
        if self.rows:
            self.online.add(np.array(self.rows))
            self.rows = []
        return self.online.model()


def train_start_regressor(levels, shape_model, view_context, data, shapes, starts, views, placed, options, update,
                           jobs, client):
    """Learn the start regression on the displaced `starts` of every training image, each on the coarsest
    level's view that a fit from that start sees (`view_context`: as :func:`first_pass` made them). Here:
    `views` the first views, the rest made again on each pass from `data`'s images, `placed` each view's
    offset and f ``(S, 4)``. On a cluster or a pool of
    :data:`REGRESSION_POOL_JOBS` or more: each pass makes every image's views, moves and rows there
    (:func:`_stage_work`), `placed` filled by the first; the rows are the same, so is the model."""
    level = LevelData(levels[0], shape_model, min(options["n_shape"], shape_model.n_modes), 0)
    n_samples, stages, ridge = int(options["n_samples"]), int(options["n_stages"]), float(options["ridge"])
    truths = _TruthsInViews(shapes, n_samples, placed)
    if not regression_on_pool(jobs, client):
        make = None
        if len(views) < len(placed):
            views, make = _StartViews(views, data, starts), functools.partial(_made_views, view_context)
        return StartRegressor.train(level, views, _InViews(starts, placed), truths, stages, ridge, update, make=make,
                                    threads=threads_here(jobs, client))
    c, pose, passes = np.zeros((len(placed), level.n_shape)), np.zeros((len(placed), 4)), []

    def rows_of_stage(form, c, pose):
        context = (view_context, level, form, not passes)
        passes.append(1)
        # each image's gray channel is sent (a third of BGR's bytes): its views are the same
        items = ((i, gray_channel(image, name=f"images[{i}]"), image_starts, c[i * n_samples:(i + 1) * n_samples],
                  pose[i * n_samples:(i + 1) * n_samples])
                 for i, (image, image_starts) in enumerate(zip(data.images(), starts)))
        for (i, *_), (rows, c_i, pose_i, placed_i) in map_in_order(_stage_work, items, context, jobs, client):
            k = slice(i * n_samples, (i + 1) * n_samples)
            c[k], pose[k] = c_i, pose_i
            if placed_i is not None:
                placed[k] = placed_i
            yield rows

    return StartRegressor.train_on_rows(level, c, pose, rows_of_stage, truths, stages, ridge, update)


def _stage_work(context, item):
    """One image's part of a pass of the start regression's training (the task it maps on a pool): its
    displaced starts' views, each start moved by the previous stage and its features there (rows of
    :func:`aam.start_regression.stage_features`), with the starts' new coordinates; on the first pass
    the views' placement too, and the starts' coordinates from their shapes."""
    _, gray, image_starts, c, pose = item
    view_context, level, form, first = context
    made = _start_views(gray, image_starts, view_context)
    views, placed = [view for view, _, _ in made], None
    if first:
        placed = np.array([np.concatenate([offset, f]) for _, offset, f in made])
        c, pose = level.project_shape(_in_views(image_starts, placed), np.zeros_like(c))
    else:
        c, pose = c.copy(), pose.copy()
    rows = np.empty((len(views), level.template.size + 1), np.float32)
    stage_features(views,
                   level.warp.pixel_vertices, level.warp.barycentric, level.template, form.stages, form.basis,
                   form.geometry, c, pose, rows)
    return rows, c, pose, placed


class _InViews:
    """Each displaced start's points (its start, or its truth; `per_image`: a list of them per image,
    re-iterable) in its view's coordinates (`placed`: each view's offset and f, ``(S, 4)``), made as they
    are read."""

    def __init__(self, per_image, placed):
        self.per_image, self.placed = per_image, placed

    def __len__(self):
        return len(self.placed)

    def __iter__(self):
        k = 0
        for points in self.per_image:
            yield from _in_views(points, self.placed[k:k + len(points)])
            k += len(points)


class _TruthsInViews:
    """Each displaced start's truth (its image's landmarks: `shapes`, `n_samples` starts an image) in its
    view's coordinates (`placed`, ``(S, 4)``), read a block at a time: ``truths[a:b]``, a ``(b - a, N, 2)``
    array (as :meth:`aam.start_regression.StartRegressor.train` reads a sequence)."""

    def __init__(self, shapes, n_samples, placed):
        self.shapes, self.n_samples, self.placed = shapes, n_samples, placed

    def __len__(self):
        return len(self.placed)

    def __getitem__(self, block: slice):
        rows = np.arange(*block.indices(len(self.placed)))
        if not len(rows):
            return np.empty((0,) + np.shape(self.shapes[0]))
        images = rows // self.n_samples
        shapes = np.array(self.shapes[images[0]:images[-1] + 1], dtype=np.float64)
        return _in_views(shapes[images - images[0]], self.placed[rows])


def _in_views(points, placed):
    """K point sets ``(K, N, 2)`` in the coordinates of their views (`placed`: each one's offset and f, ``(K, 4)``)."""
    return (np.asarray(points) - placed[:, None, :2] + 0.5) * placed[:, None, 2:] - 0.5


#: The training textures of every level are held (and their PCAs exact) up to this many bytes; past it, they
#: go :data:`TEXTURE_BATCH` at a time into incremental PCAs (:class:`aam.incremental_pca.IncrementalPCA`) and
#: are made again to be projected. LFPW's 805 trainset images take 40 MB.
HELD_TEXTURE_BYTES = 128 * 2 ** 20
#: Textures per batch of the incremental PCAs.
TEXTURE_BATCH = 256

#: The start regression holds its displaced starts' views (each pass of its training reads them all) up to
#: this many bytes, and makes them again on every pass past it: the IMM training set's 3,600 take 105 MB,
#: LFPW's 16,100 420 MB, which held make its regression 6.7 s against 11.5 s at 256 MB (a third of
#: them made again on each pass).
HELD_VIEW_BYTES = 512 * 2 ** 20


class _StartViews:
    """What :meth:`StartRegressor.train` makes each displaced start's view of (:func:`_made_views`): the `held`
    views first (up to HELD_VIEW_BYTES), then, for the rest, the gray image and the start, the view made
    again on every pass rather than held (20 starts of ~30 KB per image would hold ~0.5 GB for 800
    images). Made here, on this process's threads: on a pool, sending the views back costs more than
    making them (LFPW trainset, half of its 16,100 views: 1.8 s here, 2.6 to 5.7 s on 2 processes)."""

    def __init__(self, held, data, starts):
        self.held, self.data, self.starts = held, data, starts

    def __len__(self):
        return len(self.data) * int(self.starts.options["n_samples"])

    def __iter__(self):
        yield from self.held
        skip = len(self.held)                  # views held, from the first images on
        for image, image_starts in zip(self.data.images(), self.starts):
            if skip >= len(image_starts):
                skip -= len(image_starts)
                continue
            gray = gray_channel(image)
            yield from ((gray, start) for start in image_starts[skip:])
            skip = 0


def _made_views(context, items):
    """The views of a batch of :class:`_StartViews`' items: the views held as they are, the others made
    of their ``(gray, start)``, each image's together (:func:`_start_views`)."""
    def image_of(item):                        # None for a view held
        return None if isinstance(item, np.ndarray) else id(item[0])

    views = []
    for image, group in itertools.groupby(items, key=image_of):
        group = list(group)
        if image is None:
            views.extend(group)
        else:
            views.extend(view for view, _, _ in _start_views(group[0][0], [start for _, start in group], context))
    return views


def _start_views(gray, starts, context):
    """The coarsest level's views ``(view, offset, f)`` fits from `starts` make (as :meth:`aam.fitting.Fitter.fit`,
    :func:`aam.fitting.views.start_views`); `context`: the coarsest and the finest levels' reference scales,
    the mean and the features."""
    (coarse_scale, fine_scale), mean, features = context
    return start_views(gray, starts, fine_scale, coarse_scale, mean, features)


def sampled_texture(warp, gray, points, factor, features):
    """Texture of `gray` at `points` on `warp`'s frame, the image first
    downscaled by `factor` (when < 1) so the frame does not alias."""
    small, f = downscale(gray, min(1.0, factor))
    return warp.sample(compute_features(small, features), (points + 0.5) * f - 0.5)
