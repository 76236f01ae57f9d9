"""The AAM fitter: an update rule precomputed on a model's levels, fitted coarse to fine.

``Fitter(model, method="aic")`` builds, once, everything a fit with those
settings needs: per level, the rule's matrices on that level's frame
(:class:`~aam.fitting.algorithms.LevelData` and the rule), and the start
regression reduced to the coarsest level. :meth:`Fitter.fit` then reads
the image region around the start (:mod:`.views`), moves the start by the
regression, runs a batch of starts at the coarsest level and the best on
the finer levels (:func:`fit_levels`, or one compiled call for a single
project-out start, :mod:`.project_out`), and returns a
:class:`~aam.fitting.result.FitResult`.

:meth:`aam.AAM.fit` keeps one fitter per setting it was asked for
(:meth:`aam.AAM.fitter`), so a loop of fits precomputes once.

Examples
--------
>>> data = aam.load_dataset("data/synthetic/train")
>>> model = aam.AAM.train(data.images[:20], data.shapes[:20], detector=False,
...                       start_regression={"n_samples": 2})
>>> fitter = Fitter(model, method="poic")
>>> image, truth = data[0]
>>> result = fitter.fit(image, box=aam.evaluation.bounding_box(truth))
>>> result.points.shape, result.method
((68, 2), 'poic')
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from ..errors import ParameterError, ParameterTypeError
from ..boxes import detected_faces
from ..limits import MAX_PRIOR_WEIGHT, MAX_STARTS
from ..shape_model import project_shapes
from ..start_regression import StartRegressor
from ..validation import (as_bool, as_choice, as_count, as_index, as_list, as_number, as_points, check_image,
                          check_on_image, on_image, per_level_counts)
from .algorithms import ALGORITHMS, LevelData
from .criteria import check_history_size, parse_criteria
from .hypotheses import STATUS_NAMES, Hypotheses
from .project_out import fit_single_start, project_out_levels
from .result import FitResult
from .views import fit_region, level_view

__all__ = ["Fitter", "FitterSettings", "fitter_settings", "fit", "fit_levels", "run_level", "search_starts",
           "start_offsets",
           "REGRESSED_STARTS", "SEARCH_STARTS", "FINALISTS", "BOX_START_SCALES",
           "DEFAULT_FIT_SHAPE_MODES", "DEFAULT_FIT_APPEARANCE_MODES"]

#: Shape modes fitted by default: (coarsest level, the others).
DEFAULT_FIT_SHAPE_MODES = (3, 15)
#: Appearance modes fitted by default, (coarsest level, the others) per method.
#: For the appearance-aware rules, few modes on the multi-start level: an
#: appearance model that cannot explain a misplaced face away ranks the starts
#: better (cross-validation inside the training sets, two draws of boxes: aic
#: IMM 0.0404 / 0.0347 with 30 modes, 0.0384 / 0.0333 with 5; LFPW 0.0409 /
#: 0.0411 and 0.0371 / 0.0371; sic LFPW 0.0432 -> 0.0384), and the search costs
#: 20-25% less. Project-out gained neither time nor failures there (LFPW fail
#: 0.225 -> 0.255), so it keeps 30. After the start regression, with its 5
#: starts, 5 modes still win (aic IMM 0.0275 vs 0.0274 with 30, LFPW 0.0350 vs 0.0365).
DEFAULT_FIT_APPEARANCE_MODES = {"aic": (5, 30), "sic": (5, 30), "poic": (30, 30)}
#: (A model's ``meta["fit_defaults"]["appearance_modes"]`` may replace these per method: the
#: bundled face68 model's cross-validation chose (5, 50) for aic.)

#: The shape prior's weight, a factor on the residual noise variance (see
#: :mod:`aam.fitting.algorithms`), for a model that carries none of its own
#: (``meta["fit_defaults"]["prior_weight"]``, per method). From the true
#: landmarks a held-out face drifts less with it (face68, a held-out fold:
#: 0.0286 with 1, 0.0270 with 12): the weight the training textures give is too
#: small for faces the model never saw. Chosen on held-out faces, never the test
#: sets: cross-validation inside the training sets (``benchmarks/cv_defaults.py``,
#: mean error from perturbed boxes, weight 1 / 4 / 12): aic IMM 0.0273 / 0.0271 /
#: 0.0266, LFPW 0.0325 / 0.0311 / 0.0296; poic IMM 0.0287 / 0.0274 (12), LFPW
#: 0.0486 / 0.0439 (12); and three folds of the face68 training set
#: (``benchmarks/cv_face68_search.py``, aic, folds 1 / 2 / 3): 1: 0.0304 / 0.0320 /
#: 0.0317; 4: 0.0292 / 0.0305 / 0.0306; 8: 0.0291 / 0.0302 / 0.0306; 12: 0.0288 /
#: 0.0298 / 0.0303; 16: 0.0287 / 0.0310 / 0.0299; 24: 0.0292 / 0.0317 / 0.0292.
DEFAULT_PRIOR_WEIGHT = 12.0

#: Starts at the coarsest level by default: after the start regression, the
#: regressed start and its 4 diagonal neighbours for the appearance-aware
#: rules, the regressed start alone for project-out (the fast rule); 45
#: (:func:`start_offsets`) without it. Cross-validation inside the training
#: sets (``benchmarks/cv_defaults.py``), mean error with 1 / 5 starts: aic IMM
#: 0.0280 / 0.0275, LFPW 0.0390 / 0.0350; sic 0.0280 / 0.0274, 0.0395 / 0.0357;
#: poic 0.0292 / 0.0291, 0.0472 / 0.0430. The 45-start search without the
#: regression: aic 0.0375 and 0.0381, poic 0.0438 and 0.0501.
REGRESSED_STARTS = {"aic": 5, "sic": 5, "poic": 1}
#: Hypotheses of the coarsest level (of each start scale) fitted on the finer levels, the fit being
#: the one with the least residual on the finest (``Fitter.fit(n_finalists=...)``).
FINALISTS = {"aic": 1, "sic": 1, "poic": 1}
#: Scales of a start from a box (about its centre), each regressed and searched at the coarsest level
#: on its own, the best of each fitted together on the finer levels (the best third kept every few
#: iterations) and the least residual on the finest kept (``Fitter.fit(start_scales=...)``): a box
#: says little of the face's scale. Chosen on held-out training faces, never the test set: three
#: folds of the face68 training set (``benchmarks/cv_face68_search.py``: every fifth HELEN face, two
#: folds of 174, and every fifth LFPW trainset face, 161, each fold's model trained on the rest), aic
#: mean error, folds 1 / 2 / 3 (their mean): the box alone 0.0327 / 0.0365 / 0.0334 (0.0342);
#: (0.85, 1.15) 0.0304 / 0.0320 / 0.0317 (0.0314); (1, 0.85) 0.0300 / 0.0333 / 0.0330 (0.0321);
#: (1, 0.9, 1.1) 0.0302 / 0.0344 / 0.0316 (0.0321); (1, 0.8, 1.2) 0.0297 / 0.0326 / 0.0320 (0.0314);
#: (1, 0.85, 1.15) 0.0297 / 0.0319 / 0.0310 (0.0309), with 2 finalists 0.0297 / 0.0310 / 0.0300
#: (0.0302); the box alone with 3 finalists 0.0315 / 0.0346 / 0.0311 (0.0324). The two-scale search
#: is the one within 1.5x the one-start time (1.4x; three scales 1.8x, with 2 finalists 2.3x).
#: A shape-prior term in the choice (residual + 0.001-0.004 |c|^2) did not help. Project-out, the
#: fast rule, keeps its one start.
BOX_START_SCALES = {"aic": (0.85, 1.15), "sic": (0.85, 1.15), "poic": (1.0,)}
SEARCH_STARTS = 45


class FitterSettings(NamedTuple):
    """A fitter's settings, checked and expanded to one value per level (:func:`fitter_settings`)."""

    method: str
    prior: bool
    levels: tuple          # indices of the model's levels used, coarse to fine
    n_shape: tuple         # shape modes per used level
    n_appearance: tuple    # appearance modes per used level
    prior_weight: float    # the shape prior's factor on the noise variance


def fitter_settings(model, method: str = "aic", prior: bool = True, n_shape=None, n_appearance=None,
                    levels=None, prior_weight=None) -> FitterSettings:
    """The settings of :class:`Fitter` checked against `model` and expanded per level.

    Raises
    ------
    ParameterTypeError
        For a model that is no AAM, or an option of the wrong type (a `prior` that is no bool).
    ParameterError
        For an unknown method, a bad level index or a bad mode count.
    """
    if getattr(model, "kind", None) != "AAM":
        raise ParameterTypeError(f"model: expected an aam.AAM, got {type(model).__name__}")
    as_choice(method, tuple(ALGORITHMS), "method")
    prior = as_bool(prior, "prior")
    n_model = len(model.levels)
    if levels is None:
        indices = tuple(range(n_model))
    else:
        indices = [as_index(v, n_model, "levels") for v in as_list(levels, "levels", scalar=True)]
        if not indices or sorted(set(indices)) != indices:
            raise ParameterError(f"levels: expected increasing distinct indices, got {levels!r}")
        indices = tuple(indices)
    n = len(indices)
    shape_default = [DEFAULT_FIT_SHAPE_MODES[0]] + [DEFAULT_FIT_SHAPE_MODES[1]] * (n - 1)
    shape_counts = per_level_counts(n_shape, n, model.shape_model.n_modes, "n_shape", shape_default)
    # a model may carry its own (coarsest, finer) defaults per method, chosen when it was built
    defaults = (model.meta or {}).get("fit_defaults") or {}
    own = defaults.get("appearance_modes") or {}
    coarse, finer = own.get(method, DEFAULT_FIT_APPEARANCE_MODES[method])
    # a one-level fit's only level is also its finest: all its appearance modes
    app_default = [coarse] + [finer] * (n - 1) if n > 1 else [finer]
    app_counts = per_level_counts(n_appearance, n, None, "n_appearance", app_default)
    if prior_weight is None:
        prior_weight = (defaults.get("prior_weight") or {}).get(method, DEFAULT_PRIOR_WEIGHT)
    prior_weight = as_number(prior_weight, "prior_weight", 0.0, MAX_PRIOR_WEIGHT, limit="aam.limits.MAX_PRIOR_WEIGHT")
    return FitterSettings(method, prior, indices, tuple(shape_counts), tuple(app_counts), float(prior_weight))


class Fitter:
    """Fits an AAM to images with one update rule, coarse to fine.

    The rule's matrices are precomputed for every level used, once; a fit
    is then only the image's work. In the manner of menpofit's
    ``LucasKanadeAAMFitter(aam, algorithm_cls, n_shape, n_appearance)``.

    Parameters
    ----------
    model : aam.AAM
    method : {"aic", "sic", "poic"}
        Alternating, simultaneous or project-out inverse compositional
        (:mod:`aam.fitting.algorithms`).
    prior : bool
        Use the shape prior (and the appearance prior for sic / aic).
    n_shape, n_appearance : int or sequence of int, optional
        At most this many shape / appearance modes, for every level or per
        level (coarse to fine). By default the coarsest level (start
        regression and search) fits pose and 3 shape modes with 5
        appearance modes (aic, sic) or 30 (poic), the others 15 shape and
        30 appearance modes (:data:`DEFAULT_FIT_SHAPE_MODES`,
        :data:`DEFAULT_FIT_APPEARANCE_MODES`).
    levels : int or sequence of int, optional
        Which of the model's levels to fit, coarse to fine (default: all).
        The start regression, learnt on the model's coarsest level, is
        available only when that level is among them.
    prior_weight : float, optional
        The shape prior's weight, a factor on the residual noise variance
        (:data:`aam.limits.MAX_PRIOR_WEIGHT` at most); by default the model's
        own (``meta["fit_defaults"]["prior_weight"][method]``), else
        :data:`DEFAULT_PRIOR_WEIGHT`.

    Attributes
    ----------
    model : aam.AAM
    settings : FitterSettings
    algorithms : tuple
        The update rule of each level used, coarse to fine.
    reference_scales : tuple of float
        The scale of each level's frame.
    """

    def __init__(self, model, *, method: str = "aic", prior: bool = True, n_shape=None, n_appearance=None,
                 levels=None, prior_weight=None):
        self.model = model
        self.settings = s = fitter_settings(model, method, prior, n_shape, n_appearance, levels, prior_weight)
        shape_model = model.shape_model
        used = [model.levels[i] for i in s.levels]
        self.algorithms = tuple(
            ALGORITHMS[s.method](LevelData(lv, shape_model, ks, min(m, lv.texture.n_modes)), prior=s.prior,
                                 prior_weight=s.prior_weight)
            for lv, ks, m in zip(used, s.n_shape, s.n_appearance))
        self.reference_scales = tuple(lv.reference_scale for lv in used)
        regressor = model.start_regressor if s.levels[0] == 0 else None
        self._regressor = regressor
        if regressor is not None:       # the regression's own view of the coarsest level
            data = LevelData(model.levels[0], shape_model, min(regressor.n_shape, shape_model.n_modes), 0)
            self._regression_data = data
            self._regression = regressor.compiled_form(data)
        self._no_regression = StartRegressor.no_regression(self.algorithms[0].d)
        self._project_out_levels = {}       # eps -> the levels as the compiled project-out fit reads them

    def _refine_start(self, view, shape):
        """The start regression on the coarsest level's `view` (for :func:`fit_levels`)."""
        return self._regressor.refine(self._regression_data, view, shape, self._regression)

    @property
    def method(self) -> str:
        return self.settings.method

    @property
    def has_start_regression(self) -> bool:
        """Whether fits can move their start by the model's start regression."""
        return self._regressor is not None

    def __repr__(self):
        s = self.settings
        return (f"Fitter(method={s.method!r}, prior={s.prior}, levels={list(s.levels)}, "
                f"n_shape={list(s.n_shape)}, n_appearance={list(s.n_appearance)}, prior_weight={s.prior_weight:g})")

    def residual_range(self) -> tuple[float, float]:
        """Typical RMS texture residuals at the finest level: ``(good, unrelated)``.

        A good fit's residual is about the in-sample noise level of the
        texture PCA (``sqrt(noise_var)``), that of a texture unrelated to the
        model about ``sqrt(1 + mean(template**2))`` (textures are normalised
        to unit RMS). The tracker places its loss threshold between them
        when none was calibrated.
        """
        d = self.algorithms[-1].d
        return float(np.sqrt(d.noise_var)), float(np.sqrt(1.0 + np.mean(d.template.astype(np.float64) ** 2)))

    def fit(self, image: np.ndarray, *, box=None, initial_shape=None, criteria=None, n_starts: int | None = None,
            regress: bool | None = None, keep_history: bool = True, n_finalists: int | None = None,
            start_scales=None) -> FitResult:
        """Fit the model to `image`, coarse to fine.

        Parameters
        ----------
        image : ndarray
            Gray or BGR, as OpenCV loads it.
        box : (x, y, w, h), optional
            Landmark-box-like face box; the mean shape is placed in it as
            training learnt. With neither `box` nor `initial_shape`, the
            largest face the model's detector finds
            (:func:`aam.boxes.detected_faces`).
        initial_shape : (N, 2) array_like, optional
            Start from these landmarks instead.
        criteria : (type, max_iter, eps), optional
            OpenCV-style termination per level; `eps` in reference-frame
            pixels of mean landmark motion. Default ``(COUNT|EPS, 30, 0.2)``.
        n_starts : int, optional
            Starts tried together at the coarsest level (the given one and
            its neighbours in shift, scale and the first shape mode, see
            :func:`start_offsets`); the best third by texture residual is
            kept every few iterations and the best goes on to the finer
            levels. By default, after the start regression, 5 for aic and
            sic and 1 for poic; 45 without it (:data:`REGRESSED_STARTS`).
        regress : bool, optional
            Move the start with the model's start regression
            (:mod:`aam.start_regression`) before fitting. By default, when
            the fitter has one (:attr:`has_start_regression`).
        keep_history : bool
            Record the landmarks after every iteration.
        n_finalists : int, optional
            The best this many hypotheses of the coarsest level (of each
            start scale) go on to the finer levels, fitted together (the best
            third kept every few iterations); the one with the least texture
            residual on the finest level is the fit. By default
            :data:`FINALISTS` of the method (1).
        start_scales : float or sequence of float, optional
            Scales of the start about its centre (each in [0.5, 2]): each is
            moved by the start regression and searched at the coarsest level
            on its own. By default, from a box, :data:`BOX_START_SCALES` of the
            method (aic, sic: the box 15% smaller and the box 15% larger);
            from an `initial_shape`, that shape alone.

        Returns
        -------
        FitResult
            ``status`` is ``"diverged"`` when the fit ended with less than a quarter of its landmarks
            on the image (:data:`aam.validation.MIN_ON_IMAGE`).

        Raises
        ------
        ParameterTypeError, ParameterError
            For an option of the wrong type or value (naming it).
        ImageError
            For an image that is not one, or smaller than 2 x 2 pixels.
        FitError
            When less than a quarter of the start lies on the image (naming the box and the image size),
            or, without a box, when no face is detected.
        """
        t_start = time.perf_counter()
        model, method = self.model, self.settings.method
        max_iter, eps = parse_criteria(criteria)
        check_history_size(max_iter, len(self.algorithms), model.n_points)
        keep_history = as_bool(keep_history, "keep_history")
        if regress is None:
            regress = self._regressor is not None
        elif as_bool(regress, "regress") and self._regressor is None:
            raise ParameterError("regress: the model has no start regression (trained without it, or by an older "
                                 "version, or its coarsest level is not fitted); retrain it, or fit with "
                                 "regress=False")
        n_starts = (REGRESSED_STARTS[method] if regress else SEARCH_STARTS) if n_starts is None \
            else as_count(n_starts, "n_starts", 1, MAX_STARTS, "aam.limits.MAX_STARTS")
        from_box = initial_shape is None
        n_finalists = FINALISTS[method] if n_finalists is None else \
            as_count(n_finalists, "n_finalists", 1, MAX_STARTS, "aam.limits.MAX_STARTS")
        n_finalists = min(n_finalists, n_starts)
        if start_scales is None:
            start_scales = BOX_START_SCALES[method] if from_box else (1.0,)
        else:
            start_scales = tuple(as_number(v, "start_scales", 0.5, 2.0)
                                 for v in as_list(start_scales, "start_scales", scalar=True))
        if not 1 <= len(start_scales) * n_starts <= MAX_STARTS:
            raise ParameterError(f"start_scales: expected 1 to {MAX_STARTS} starts in all (aam.limits.MAX_STARTS), "
                                 f"got {len(start_scales)} scales of {n_starts} starts")
        check_image(image)
        if initial_shape is not None:
            start = as_points(initial_shape, n_points=model.n_points, name="initial_shape", spread=True)
        elif box is not None:
            start = model.shape_from_box(box)
        else:
            faces, kind = detected_faces(model, image)
            start = model.shape_from_box(faces[0], kind=kind)
        check_on_image(start, image.shape, None if initial_shape is not None else box)
        mean = model.shape_model.mean
        gray, origin, block = fit_region(image, start, self.reference_scales[-1], mean)

        algos = self.algorithms
        if method == "poic" and n_starts == 1 and len(start_scales) == 1:
            levels = self._project_out_levels.get(eps)
            if levels is None:
                levels = self._project_out_levels[eps] = project_out_levels(algos, self.reference_scales, eps)
            shape, history, costs, n_iter, status, c, settled = fit_single_start(
                levels, self._regression if regress else self._no_regression, mean, model.features, gray, origin,
                block, start, max_iter, keep_history)
        else:
            refine = self._refine_start if regress else None
            shape, history, costs, n_iter, status, c, settled = fit_levels(
                algos, self.reference_scales, refine, model.features, gray, origin, block, start, max_iter, eps,
                n_starts, keep_history, n_finalists, start_scales)

        # plausibility: texture residual after the best appearance at the finest level
        algo = algos[-1]
        if settled is None:              # the fit stopped (diverged) before the finest level
            feat, offset, f = level_view(gray, shape, self.reference_scales[-1], algo.d.mean, model.features,
                                         origin, block)
            settled = Hypotheses(algo, feat, ((shape - offset + 0.5) * f - 0.5)[None], c).residuals()
        residual, b = settled
        # the fit's shape is (to the view's per-axis rounding) an instance of its first modes: a warm start
        c_full, pose_full = _coordinates(model.shape_model, shape, c)
        if not (status == "diverged" or on_image(shape, image.shape)):
            status = "diverged"             # it left the image: nothing there can confirm it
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


def _coordinates(shape_model, shape, c):
    """``shape_model.project(shape, n_iter=2, start=c)`` of a fitted shape, without the checks (a fit's
    shape is finite and spread out) where the compiled projection applies."""
    arrays = shape_model.projection_arrays()
    if arrays is None:
        return shape_model.project(shape, n_iter=2, start=c)
    start = np.zeros((1, shape_model.n_modes))
    k = min(c.shape[-1], shape_model.n_modes)
    start[0, :k] = np.ravel(c)[:k]
    c_out, pose = np.empty_like(start), np.empty((1, 4))
    project_shapes(shape[None], start, *arrays, 2, c_out, pose)
    return c_out[0], pose[0]


def fit(model, image: np.ndarray, *, method: str = "aic", prior: bool = True, n_shape=None, n_appearance=None,
        prior_weight=None, **fit_options) -> FitResult:
    """Fit `model` to `image`: :meth:`aam.AAM.fit` (the model's :class:`Fitter` for these settings)."""
    if getattr(model, "kind", None) != "AAM":
        raise ParameterTypeError(f"model: expected an aam.AAM, got {type(model).__name__}")
    return model.fitter(method=method, prior=prior, n_shape=n_shape, n_appearance=n_appearance,
                        prior_weight=prior_weight).fit(image, **fit_options)


def start_offsets(n_starts: int) -> list[tuple[float, float, float, float]]:
    """Offsets ``(dx, dy, scale, c1)`` of a multi-start search.

    Shifts are in face sizes, `c1` is added to the first shape coordinate
    (sigma units; on faces, mostly the turn of the head). The full pattern
    has 45 starts: the given position and its 4 diagonal neighbours at +-8%
    of the face size, at scales 1, 0.9 and 1.1, at first-mode offsets 0,
    -1.5 and +1.5; fewer starts take the first `n_starts` of it (5: shifts
    only, 15: shifts and scales). The given start comes first.

    Examples
    --------
    >>> start_offsets(2)
    [(0.0, 0.0, 1.0, 0.0), (-0.08, -0.08, 1.0, 0.0)]
    >>> len(start_offsets(100))
    45
    """
    n_starts = as_count(n_starts, "n_starts", 1, MAX_STARTS, "aam.limits.MAX_STARTS")
    shifts = [(0.0, 0.0), (-0.08, -0.08), (0.08, -0.08), (-0.08, 0.08), (0.08, 0.08)]
    offsets = [(dx, dy, s, m) for m in (0.0, -1.5, 1.5) for s in (1.0, 0.9, 1.1) for dx, dy in shifts]
    return offsets[:n_starts]


def run_level(algo, feat: np.ndarray, shapes: np.ndarray, c: np.ndarray, max_iter: int, eps: float,
              to_image=None, keep: int = 1, prune: bool = True, groups=None) -> Hypotheses:
    """Fit K hypotheses on one level; with several, keep the best third by
    texture residual every few iterations (`prune`) until `keep` are left,
    and the best `keep` at the end, best first. With `groups` (K labels),
    all that within each group: `keep` of each are left."""
    hyp = Hypotheses(algo, feat, shapes, c, max_iter)
    if groups is not None:
        hyp.labels = np.asarray(groups, np.int64)
    n_groups = len(_distinct(hyp.labels))
    it = 0
    round_len = max(2, max_iter // 6)
    while it < max_iter and hyp.active.any():
        hyp.step(eps, to_image)
        it += 1
        if prune and len(hyp.c) > keep * n_groups and (it % round_len == 0 or not hyp.active.any()):
            res, _ = hyp.residuals()
            res[hyp.is_diverged()] = np.inf
            done = not hyp.active.any()
            hyp.keep(_best_of_groups(res, hyp.labels, lambda n: keep if done else max(keep, n // 3)))
    res = hyp.settle()
    if len(hyp.c) > 1:
        res[hyp.is_diverged()] = np.inf
        hyp.keep(_best_of_groups(res, hyp.labels, lambda n: keep))
    return hyp


def _distinct(labels: np.ndarray) -> list:
    """The distinct labels, ascending (a few; ``np.unique`` imports ``numpy.ma`` at its first call: 60 ms
    of the first fit of a process)."""
    return sorted(set(labels.tolist()))


def _best_of_groups(res: np.ndarray, labels: np.ndarray, count) -> np.ndarray:
    """Indices of the `count(n)` least residuals of each group of n (by `labels`), best first."""
    groups = _distinct(labels)
    if len(groups) == 1:
        return np.argsort(res, kind="stable")[:count(len(res))]
    kept = np.concatenate([idx[np.argsort(res[idx], kind="stable")[:count(len(idx))]]
                           for idx in (np.flatnonzero(labels == g) for g in groups)])
    return kept[np.argsort(res[kept], kind="stable")]


def search_starts(algo, feat: np.ndarray, start: np.ndarray, refine, scales, n_starts: int, keep: int,
                  max_iter: int, eps: float, to_image=None) -> Hypotheses:
    """The coarsest level's search: for each of `scales` of `start` (about its centre, in the view),
    the start regression (`refine`, None: none) and `n_starts` around it (:func:`start_offsets`),
    all fitted in one batch, pruned within each scale's group (:func:`run_level`): the best `keep`
    of each, best first by residual."""
    d = algo.d
    centre = start.mean(axis=0)
    regressed = [(start - centre) * k + centre for k in scales]
    if refine is not None:
        regressed = [refine(feat, s) for s in regressed]
    groups = np.repeat(np.arange(len(scales)), n_starts)
    if n_starts > 1:
        offsets = np.array(start_offsets(n_starts))
        starts = []
        for s0 in regressed:
            size = float(np.mean(s0.max(axis=0) - s0.min(axis=0)))
            middle = s0.mean(axis=0)
            starts += [(s0 - middle) * m + middle + np.array([dx, dy]) * size for dx, dy, m, _ in offsets]
        starts = np.stack(starts)
        c0, pose0 = d.project_shape(starts, np.zeros((len(starts), d.n_shape)))
        if d.n_shape:
            c0[:, 0] += np.tile(offsets[:, 3], len(scales))
            starts = d.shape_of(c0, pose0)
        hyp = run_level(algo, feat, starts, c0, max_iter, eps, to_image, keep=keep, groups=groups)
    else:
        hyp = run_level(algo, feat, np.stack(regressed), np.zeros((len(scales), d.n_shape)), max_iter, eps,
                        to_image, groups=groups)
    if to_image is not None and refine is not None:
        for h, g in zip(hyp.history, hyp.labels):     # the regressed start begins each one's history
            h.insert(0, to_image(regressed[g]))
    return hyp


def fit_levels(algos, ref_scales, refine, features: str, gray: np.ndarray, origin: np.ndarray, block: int,
               start: np.ndarray, max_iter: int, eps: float, n_starts: int, keep_history: bool,
               n_finalists: int = 1, start_scales=(1.0,)):
    """The levels of a fit, coarse to fine, from `start` (image coordinates), for any update rule.

    Parameters
    ----------
    algos : sequence
        The update rule of each level, coarse to fine.
    ref_scales : sequence of float
        Each level's frame scale.
    refine : callable or None
        ``refine(view, shape) -> shape``: the start regression on the
        coarsest level's view (None: no regression).
    features : str
    gray, origin, block
        The fit's region (:func:`aam.fitting.views.fit_region`).
    start : (N, 2) ndarray
    max_iter, eps : int, float
    n_starts : int
        Starts at the coarsest level (:func:`start_offsets`).
    keep_history : bool
    n_finalists : int
        The best this many hypotheses of the coarsest level (of each start
        scale) are fitted together on the finer levels, the best third kept
        every few iterations, and the one with the least residual on the
        finest is the fit.
    start_scales : sequence of float
        Scales of the start about its centre, each regressed and searched on
        its own at the coarsest level (:func:`search_starts`); the best
        `n_finalists` of each go on to the finer levels.

    Returns
    -------
    shape, history, costs, n_iter, status, c
        As :class:`~aam.fitting.result.FitResult` holds them; `c` the last level's coordinates (1, n).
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
    for i, (scale, algo) in enumerate(zip(ref_scales, algos)):
        d = algo.d
        feat, offset, f = level_view(gray, shape, scale, d.mean, features, origin, block)
        to_image = (lambda p, f=f, offset=offset: (p + 0.5) / f - 0.5 + offset) if keep_history else None
        s0 = (shape - offset + 0.5) * f - 0.5
        if i == 0:
            hyp = search_starts(algo, feat, s0, refine, start_scales, n_starts, n_finalists, max_iter, eps,
                                to_image)
        elif len(c) > 1:
            # the finalists: fitted together on this level (in the view around the best), the best third
            # kept every few iterations, the best one on the last level
            finer = np.stack([(s - offset + 0.5) * f - 0.5 for s in finalists])
            last = i == len(algos) - 1
            hyp = run_level(algo, feat, finer, c, max_iter, eps, to_image, keep=1 if last else len(c))
        else:
            hyp = run_level(algo, feat, s0[None], c, max_iter, eps, to_image)
        c = hyp.c
        finalists = (hyp.shapes + 0.5) / f - 0.5 + offset
        costs += hyp.costs[0]
        history += hyp.history[0]
        n_iter.append(int(hyp.n_iter[0]))
        shape = (hyp.shapes[0] + 0.5) / f - 0.5 + offset
        if keep_history and hyp.history[0]:
            history[-1] = shape.copy()          # a level ends on its lowest-cost point (settle)
        status = STATUS_NAMES[hyp.status[0]]
        if status == "diverged":
            break
    settled = hyp.residuals() if len(n_iter) == len(algos) else None
    return shape, history, costs, n_iter, status, c, settled
