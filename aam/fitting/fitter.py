"""Coarse-to-fine fitting of an AAM to an image."""

import time

import cv2
import numpy as np

from ..errors import AAMError, ImageError
from ..validation import as_gray_region, as_points, check_image
from .algorithms import ALGORITHMS, _rms
from .result import FitResult

__all__ = ["fit", "parse_criteria", "DEFAULT_CRITERIA"]

BACKTRACK_TOLERANCE = 0.01   # a step may raise the cost by 1% (appearance re-estimation) before it is taken back
#: A level also stops, on its best point, after STALL_PATIENCE costs in a row
#: none of which is STALL_GAIN (relative) below the best: it circles its minimum.
STALL_GAIN = 1e-3
STALL_PATIENCE = 3
#: Per level: at most 30 iterations, stop when the landmarks move less than 0.2
#: frame pixels (~0.3% of the face). Cross-validation inside the training
#: sets, eps 0.1 / 0.2 / 0.3: aic IMM 0.0274 / 0.0274 / 0.0273, LFPW 0.0360 /
#: 0.0359 / 0.0363; poic IMM 0.0290 / 0.0289 / 0.0288, LFPW 0.0491 / 0.0492 /
#: 0.0494; a poic fit takes 0.87x the time at 0.2 and 0.81x at 0.3.
DEFAULT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.2)


def parse_criteria(criteria):
    """``(max_iter, eps)`` from an OpenCV criteria tuple ``(type, max_iter, eps)``.

    `eps` is the mean landmark motion, in pixels of each level's reference
    frame, below which that level stops: coarse levels, whose pixels are
    larger, stop sooner in image terms.
    """
    if criteria is None:
        criteria = DEFAULT_CRITERIA
    try:
        kind, max_iter, eps = criteria
        kind, max_iter, eps = int(kind), int(max_iter), float(eps)
    except (TypeError, ValueError):
        raise ValueError(f"criteria: expected (type, max_iter, eps), got {criteria!r}") from None
    use_count = bool(kind & cv2.TERM_CRITERIA_COUNT)
    use_eps = bool(kind & cv2.TERM_CRITERIA_EPS)
    if not (use_count or use_eps):
        raise ValueError("criteria: type must include TERM_CRITERIA_COUNT and/or TERM_CRITERIA_EPS")
    if use_count and max_iter < 0:
        raise ValueError(f"criteria: max_iter must be >= 0, got {max_iter}")
    if use_eps and not eps > 0:
        raise ValueError(f"criteria: eps must be > 0, got {eps}")
    return (max_iter if use_count else 1000), (eps if use_eps else 0.0)


#: Margin of a level's view around the shape, in face sizes (plus 8 pixels).
VIEW_PAD = 0.6
#: How far, in face sizes, a fit may move beyond the start's views: the part
#: of the image converted to gray (once per fit) is the start's box with
#: ``VIEW_PAD + FIT_SLACK`` face sizes around it.
FIT_SLACK = 0.5


def _fit_region(image, shape, fine_scale, model_mean):
    """The part of `image` a fit from `shape` reads, as float gray, its origin and block size.

    Only that part is converted and checked (a face in a large video frame is
    a small part of it); the whole image when the shape lies (almost) off it.
    It is averaged once over blocks of ``k`` x ``k`` pixels, ``k`` the whole
    part of the reduction the finest level needs at this start (at
    `fine_scale`), so each level's view only finishes the reduction on a
    small image. `image` has passed :func:`~aam.validation.check_image`.

    Returns
    -------
    region : (h, w) float32
    origin : (2,) ndarray
        The image position of the region's first block's corner pixel.
    k : int
        The block size: image point ``p`` is ``(p - origin + 0.5) / k - 0.5`` in the region.
    """
    from .. import compiled

    box = compiled.crop_box(shape, VIEW_PAD + FIT_SLACK, 16.0, image.shape[1], image.shape[0])
    k = int(np.floor(compiled.similarity_scale(model_mean, shape) / fine_scale + 1e-9))
    k = max(1, min(k, (box[2] - box[0]) // 2, (box[3] - box[1]) // 2))
    region = as_gray_region(image, box, k)
    if min(region.shape) < 2:                   # the kernels read 2 x 2 neighbourhoods
        raise ImageError(f"image: {region.shape[1]} x {region.shape[0]} pixels is too small to fit a model to")
    return region, np.array(box[:2], float), k


def _level_view(gray, shape, ref_scale, model_mean, features, origin=(0.0, 0.0), block=1):
    """Crop around `shape` and downscale so the face matches the frame's resolution
    (:func:`aam.compiled.level_view`).

    `gray` is the part of the image whose top-left pixel is at `origin`,
    averaged over `block` x `block` pixel blocks (:func:`_fit_region`, which
    also checks it is at least 2 x 2).
    Returns the feature image and the map ``p_level = (p - offset + 0.5) * f - 0.5``.
    """
    from .. import compiled

    local = (shape - origin + 0.5) / block - 0.5
    view, x0, y0, fx, fy = compiled.level_view(gray, local, model_mean, ref_scale, VIEW_PAD, 8.0 / block,
                                               features == "igo")
    offset = np.array([x0 * block + origin[0], y0 * block + origin[1]])
    return (view if features == "igo" else view[:, :, 0]), offset, np.array([fx / block, fy / block])


def _normalise_rows(textures):
    """Each texture (row) to zero mean and unit standard deviation (float32, (K, D))."""
    from .. import compiled

    flat = np.ascontiguousarray(textures.reshape(len(textures), -1), dtype=np.float32)
    out = np.empty_like(flat)
    compiled.normalise_rows(flat, out)
    return out


#: Starts at the coarsest level by default: after the start regression, the
#: regressed start and its 4 diagonal neighbours for the appearance-aware
#: rules, the regressed start alone for project-out (the fast rule); 45
#: (:func:`start_offsets`) without it. Cross-validation inside the training
#: sets (``benchmarks/cv_defaults.py``), mean error with 1 / 5 starts: aic IMM
#: 0.0280 / 0.0275, LFPW 0.0390 / 0.0350; sic 0.0280 / 0.0274, 0.0395 / 0.0357;
#: poic 0.0292 / 0.0291, 0.0472 / 0.0430. The 45-start search without the
#: regression: aic 0.0375 and 0.0381, poic 0.0438 and 0.0501.
REGRESSED_STARTS = {"aic": 5, "sic": 5, "poic": 1}
SEARCH_STARTS = 45

#: Hypothesis states, as the compiled step writes them (codes 0, 1, 2).
STATUS_NAMES = ("max_iter", "converged", "diverged")
DIVERGED = 2
MAX_COORDINATE = 10.0    # a step taking a shape coordinate beyond this many sigmas diverged
CLIP_COORDINATE = 4.0    # coordinates are clipped to +-this many sigmas


def _limits(eps, d):
    """The step rule's limits (:func:`aam.compiled.advance_hypotheses`) on level `d`."""
    return (BACKTRACK_TOLERANCE, float(eps), float(d.ref_scale), MAX_COORDINATE, CLIP_COORDINATE, STALL_GAIN,
            float(STALL_PATIENCE))


class _Hypotheses:
    """K fits running together on one level: shapes, coordinates, states.

    Each step is a Gauss-Newton step of the update rule; a step after which
    the cost went up is taken back and retried at half the length (a simple
    backtracking line search), so a fit never walks away from a better point.
    The bookkeeping of a step is one compiled call
    (:func:`aam.compiled.advance_hypotheses`) on the arrays kept here.
    """

    def __init__(self, algo, feat, shapes, c, max_iter=0):
        d = algo.d
        self.algo, self.feat = algo, feat
        self.c, self.pose = d.project_shape(shapes, c)
        self.shapes = d.shape_of(self.c, self.pose)
        self.textures = _normalise_rows(d.warp.sample(feat, self.shapes))
        self.fresh = np.ones(len(shapes), bool)          # textures[k] is what shapes[k] samples
        start = algo.start(self.textures)
        self.stateful = start is not None
        k = len(shapes)
        # a stateless rule gets an empty state, so the compiled step has one form
        self.state = np.ascontiguousarray(start, dtype=np.float64) if self.stateful else np.zeros((k, 0))
        self.active = np.ones(k, bool)
        self.status = np.zeros(k, np.int64)
        self.n_iter = np.zeros(k, np.int64)
        self.cost_table = np.zeros((k, max(max_iter, 1)))
        self.updated = np.zeros(k, bool)
        self.history = [[] for _ in range(k)]
        # the lowest-cost point, and the last accepted point with the step taken from it
        self.best_cost = np.full(k, np.inf)
        self.best = (self.shapes.copy(), self.c.copy(), self.pose.copy(), self.state.copy())
        self.base = (self.shapes.copy(), self.c.copy(), self.pose.copy(), self.state.copy())
        self.last_delta = np.zeros((k, d.n_params))
        self.step_length = np.ones(k)
        self.stalled = np.zeros(k, np.int64)

    @property
    def costs(self):
        """Each hypothesis' cost per iteration so far."""
        return [list(row[:n]) for row, n in zip(self.cost_table, self.n_iter)]

    def is_diverged(self):
        return self.status == DIVERGED

    def step(self, eps, to_image):
        """One iteration of every active hypothesis; `eps` in this level's frame pixels."""
        from .. import compiled

        algo, d = self.algo, self.algo.d
        idx = np.flatnonzero(self.active)
        every = len(idx) == len(self.active)
        textures = self.textures if every else self.textures[idx]
        c = self.c if every else self.c[idx]
        state = (self.state if every else self.state[idx]) if self.stateful else None
        delta, cost, state = algo.step(textures, c, state)
        new_state = np.ascontiguousarray(state, dtype=np.float64) if self.stateful else self.state[:len(idx)]
        track = (self.best_cost, self.last_delta, self.step_length, self.status, self.active, self.n_iter,
                 self.cost_table, self.updated, self.stalled)
        limits = _limits(eps, d)
        compiled.advance_hypotheses(idx, np.ascontiguousarray(cost, dtype=np.float64),
                                    np.ascontiguousarray(delta, dtype=np.float64), new_state, limits,
                                    (self.shapes, self.c, self.pose, self.state), self.best, self.base, track,
                                    d.geometry)
        if to_image is not None:
            for i in idx[self.updated[idx]]:
                self.history[i].append(to_image(self.shapes[i]))
        self.fresh[idx] = False
        self._resample(np.flatnonzero(self.active))

    def _resample(self, which):
        """Sample the textures of hypotheses `which` (indices) at their shapes."""
        d = self.algo.d
        if len(which) == len(self.shapes):
            self.textures = _normalise_rows(d.warp.sample(self.feat, self.shapes))
        elif len(which):
            self.textures[which] = _normalise_rows(d.warp.sample(self.feat, self.shapes[which]))
        self.fresh[which] = True

    def settle(self):
        """End the level on each hypothesis' lowest-cost point (the last step is not yet evaluated)."""
        cost, _ = self.residuals()
        back = np.flatnonzero(cost > self.best_cost)
        if len(back):
            for now, best in zip((self.shapes, self.c, self.pose, self.state), self.best):
                now[back] = best[back]
            self.fresh[back] = False
        return np.minimum(cost, self.best_cost)

    def residuals(self):
        """RMS residual of each hypothesis after the appearance model's best fit, and that appearance."""
        d = self.algo.d
        self._resample(np.flatnonzero(~self.fresh))
        tex = self.textures
        b = self.algo.appearance(tex, self.state if self.stateful else None)
        r = tex - d.template - b.astype(np.float32) @ d.A
        return _rms(r), b

    def keep(self, which):
        """Drop every hypothesis but `which` (indices)."""
        which = np.asarray(which)
        for name in ("c", "pose", "shapes", "textures", "fresh", "state", "active", "status", "n_iter",
                     "cost_table", "updated", "best_cost", "last_delta", "step_length", "stalled"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[which]))
        self.base = tuple(np.ascontiguousarray(b[which]) for b in self.base)
        self.best = tuple(np.ascontiguousarray(b[which]) for b in self.best)
        self.history = [self.history[i] for i in which]


def start_offsets(n_starts):
    """Offsets ``(dx, dy, scale, c1)`` of a multi-start search.

    Shifts are in face sizes, `c1` is added to the first shape coordinate
    (sigma units; on faces, mostly the turn of the head). The full pattern
    has 45 starts: the given position and its 4 diagonal neighbours at +-8%
    of the face size, at scales 1, 0.9 and 1.1, at first-mode offsets 0,
    -1.5 and +1.5; fewer starts take the first `n_starts` of it (5: shifts
    only, 15: shifts and scales). The given start comes first.
    """
    shifts = [(0.0, 0.0), (-0.08, -0.08), (0.08, -0.08), (-0.08, 0.08), (0.08, 0.08)]
    offsets = [(dx, dy, s, m) for m in (0.0, -1.5, 1.5) for s in (1.0, 0.9, 1.1) for dx, dy in shifts]
    return offsets[:max(1, n_starts)]


#: Run a single project-out start's whole fit as one compiled call
#: (:func:`aam.compiled.fit_project_out`); the tests switch it off to compare
#: with the Python levels (:func:`_fit_levels`).
COMPILED_PROJECT_OUT = True


def _run_level(algo, feat, shapes, c, max_iter, eps, to_image):
    """Fit K hypotheses on one level; with several, keep the best third by
    texture residual every few iterations until one is left."""
    hyp = _Hypotheses(algo, feat, shapes, c, max_iter)
    it = 0
    round_len = max(2, max_iter // 6)
    while it < max_iter and hyp.active.any():
        hyp.step(eps, to_image)
        it += 1
        if len(hyp.c) > 1 and (it % round_len == 0 or not hyp.active.any()):
            res, _ = hyp.residuals()
            res[hyp.is_diverged()] = np.inf
            order = np.argsort(res, kind="stable")
            n = 1 if not hyp.active.any() else max(1, len(order) // 3)
            hyp.keep(order[:n])
    res = hyp.settle()
    if len(hyp.c) > 1:
        res[hyp.is_diverged()] = np.inf
        hyp.keep([int(np.argmin(res))])
    return hyp


def fit(model, image, box=None, initial_shape=None, method="aic", criteria=None, prior=True,
        n_shape=None, n_appearance=None, n_starts=None, regress=None, keep_history=True):
    """Fit `model` to `image` by inverse-compositional alignment, coarse to fine.

    See :meth:`aam.AAM.fit` for the parameters.
    """
    t_start = time.perf_counter()
    if method not in ALGORITHMS:
        raise ValueError(f"method: unknown {method!r}; choose one of {', '.join(ALGORITHMS)}")
    max_iter, eps = parse_criteria(criteria)
    check_image(image)
    if initial_shape is not None:
        start = as_points(initial_shape, n_points=model.n_points, name="initial_shape", spread=True)
    elif box is not None:
        start = model.shape_from_box(box)
    else:
        raise ValueError("fit: give a box=(x, y, w, h) or an initial_shape")
    gray, origin, block = _fit_region(image, start, model.levels[-1].reference_scale, model.shape_model.mean)
    algos = model.fitting_algorithms(method, prior=prior, n_shape=n_shape, n_appearance=n_appearance)
    regressor = getattr(model, "start_regressor", None)
    if regress is None:
        regress = regressor is not None
    elif regress and regressor is None:
        raise AAMError("regress: the model has no start regression (trained without it, or by an older "
                       "version); retrain it, or fit with regress=False")
    if n_starts is None:
        n_starts = REGRESSED_STARTS[method] if regress else SEARCH_STARTS

    if method == "poic" and n_starts == 1 and COMPILED_PROJECT_OUT:
        shape, history, costs, n_iter, status, c, settled = _fit_project_out(
            model, algos, regressor if regress else None, gray, origin, block, start, max_iter, eps, keep_history)
    else:
        shape, history, costs, n_iter, status, c, settled = _fit_levels(
            model, algos, regressor if regress else None, gray, origin, block, start, max_iter, eps, n_starts,
            keep_history)

    # plausibility: texture residual after the best appearance at the finest level
    lv, algo = model.levels[-1], algos[-1]
    if settled is None:              # the fit stopped (diverged) before the finest level
        feat, offset, f = _level_view(gray, shape, lv.reference_scale, algo.d.mean, model.features, origin,
                                       block)
        settled = _Hypotheses(algo, feat, ((shape - offset + 0.5) * f - 0.5)[None], c).residuals()
    residual, b = settled
    # the fit's shape is (to the view's per-axis rounding) an instance of its first modes: a warm start
    c_full, pose_full = model.shape_model._project(shape, n_iter=2, start=c)
    return FitResult(
        points=shape,
        initial_points=start,
        history=history,
        costs=np.array(costs),
        params={"shape": c_full, "appearance": b[0] / algo.d.tau, "pose": pose_full},
        n_iter=n_iter,
        converged=status == "converged",
        status=str(status),
        time_ms=1e3 * (time.perf_counter() - t_start),
        mahalanobis=float(np.sqrt(np.sum(c_full ** 2))),
        residual=float(residual[0]),
        method=method,
        regressed=bool(regress),
    )


def _fit_levels(model, algos, regressor, gray, origin, block, start, max_iter, eps, n_starts, keep_history):
    """The levels of a fit, coarse to fine, from `start` (image coordinates).

    Returns
    -------
    shape, history, costs, n_iter, status, c
        As :class:`FitResult` holds them; `c` the last level's coordinates (1, n).
    settled : tuple or None
        ``(residuals, appearance)`` at the finest level, or None when the fit
        stopped before it.
    """
    shape = start.copy()
    history = [start.copy()] if keep_history else []
    costs, n_iter = [], []
    status = "max_iter"
    c = np.zeros((1, algos[0].d.n_shape))
    hyp = None
    for i, (lv, algo) in enumerate(zip(model.levels, algos)):
        d = algo.d
        feat, offset, f = _level_view(gray, shape, lv.reference_scale, d.mean, model.features, origin, block)
        to_image = (lambda p, f=f, offset=offset: (p + 0.5) / f - 0.5 + offset) if keep_history else None
        s0 = (shape - offset + 0.5) * f - 0.5
        if i == 0 and regressor is not None:
            s0 = regressor.refine(model.start_level_data(), feat, s0)
            if keep_history:
                history.append(to_image(s0))
        if i == 0 and n_starts > 1:
            size = float(np.mean(s0.max(axis=0) - s0.min(axis=0)))
            centre = s0.mean(axis=0)
            offsets = np.array(start_offsets(n_starts))
            starts = np.stack([(s0 - centre) * k + centre + np.array([dx, dy]) * size
                               for dx, dy, k, _ in offsets])
            c0, pose0 = d.project_shape(starts, np.zeros((len(starts), d.n_shape)))
            if d.n_shape:
                c0[:, 0] += offsets[:, 3]
                starts = d.shape_of(c0, pose0)
            hyp = _run_level(algo, feat, starts, c0, max_iter, eps, to_image)
        else:
            hyp = _run_level(algo, feat, s0[None], c, max_iter, eps, to_image)
        c = hyp.c
        costs += hyp.costs[0]
        history += hyp.history[0]
        n_iter.append(int(hyp.n_iter[0]))
        shape = (hyp.shapes[0] + 0.5) / f - 0.5 + offset
        if keep_history and hyp.history[0]:
            history[-1] = shape.copy()          # a level ends on its lowest-cost point (settle)
        status = STATUS_NAMES[hyp.status[0]]
        if status == "diverged":
            break
    settled = hyp.residuals() if len(n_iter) == len(model.levels) else None
    return shape, history, costs, n_iter, status, c, settled


def _fit_project_out(model, algos, regressor, gray, origin, block, start, max_iter, eps, keep_history):
    """:func:`_fit_levels` for one project-out start: every level in one compiled call
    (:func:`aam.compiled.fit_project_out`), in the region's pixels."""
    from .. import compiled

    levels = tuple((lv.reference_scale, a.d.warp._pixel_vertices, a.d.warp._pixel_weights, a.d.template,
                    a.update_and_appearance, a.pull, a.d.geometry, _limits(eps, a.d))
                   for lv, a in zip(model.levels, algos))
    if regressor is not None:
        regression = regressor.compiled_form(model.start_level_data())
    else:
        d = algos[0].d
        regression = (np.zeros((0, d.template.size + 1, 1), np.float32), np.zeros((2 * model.n_points, 1)),
                      (d.mean_flat, d.scaled_modes, d.unscaled_modes))
    n_levels, n = len(levels), model.n_points
    outputs = (np.empty((n, 2)), np.empty((n, 2)), np.zeros(algos[-1].d.n_shape), np.zeros(n_levels, np.int64),
               np.zeros(n_levels, np.int64), np.zeros((n_levels, max_iter)),
               np.empty((n_levels, max(max_iter, 1), n, 2)), np.zeros(n_levels, np.int64), np.empty(1),
               np.empty(algos[-1].d.n_appearance, np.float32))
    local = (start - origin + 0.5) / block - 0.5
    n_run = compiled.fit_project_out(gray, local, model.shape_model.mean, (VIEW_PAD, 8.0 / block),
                                     model.features == "igo", levels, regression, max_iter, outputs)
    shape, regressed, c, n_iter, status, costs, trails, n_trail, cost, appearance = outputs
    to_image = (lambda p: (p + 0.5) * block - 0.5 + origin)
    history = []
    if keep_history:
        history = [start.copy()] + ([to_image(regressed)] if regressor is not None else [])
        for level in range(n_run):
            history += [to_image(p) for p in trails[level, :n_trail[level]]]
    costs = [v for level in range(n_run) for v in costs[level, :n_iter[level]]]
    status_name = STATUS_NAMES[status[n_run - 1]]
    settled = (cost, appearance[None].astype(np.float64)) if n_run == n_levels else None
    return to_image(shape), history, costs, [int(k) for k in n_iter[:n_run]], status_name, c[None], settled
