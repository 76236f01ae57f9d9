"""A single-start project-out fit, every level, in one compiled call.

Project-out (Matthews & Baker 2004) is the fast rule: template, Hessian and
update matrix are fixed, so an iteration is one warp, one residual and one
matrix-vector product -- a few microseconds, in which numpy's call
overheads would dominate. For one start (the default of ``method="poic"``
after the start regression, and every frame of a track), the whole fit --
each level's view, the start regression, the iterations and their
bookkeeping -- runs here as one compiled call (:func:`fit_project_out`).

Why two implementations: the general loop (:func:`aam.fitting.fitter.fit_levels`,
with :class:`~aam.fitting.hypotheses.Hypotheses`) runs any update rule on a
batch of starts and prunes them; this one runs one rule on one start,
several times faster. Both use the same update (the rule's precomputed
matrices) and the same compiled step bookkeeping
(:func:`~aam.fitting.hypotheses.advance_hypotheses`);
``tests/test_kernels.py::test_compiled_project_out_takes_the_python_path``
checks that they take the same path.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..jit import kernel
from ..shape_model import project_shapes, shapes_of
from ..start_regression import RegressionForm, regress_start
from ..texture_model import normalise_rows
from ..warp.sampling import sample_texture
from .algorithms import StepGeometry
from .hypotheses import (STATUS_NAMES, Point, Progress, Search, StepLimits, advance_hypotheses, copy_into,
                         copy_point, step_limits)
from .views import VIEW_PAD, make_view

__all__ = ["ProjectOutLevel", "ProjectOutOutputs", "project_out_levels", "fit_single_start", "fit_project_out",
           "project_out_level"]


class ProjectOutLevel(NamedTuple):
    """One level of a project-out fit, as :func:`fit_project_out` reads it."""

    ref_scale: float          # the scale of the level's frame
    vertices: np.ndarray      # (P, 3) int64: each frame pixel's triangle corners
    weights: np.ndarray       # (P, 3) float64: and its barycentric weights
    template: np.ndarray      # (D,) float32: the mean texture
    update: np.ndarray        # (n_p + m, D) float32: the update matrix, then the appearance modes
    pull: np.ndarray          # (n_p, n) float64: the prior's pull towards c = 0
    geometry: StepGeometry
    limits: StepLimits


class ProjectOutOutputs(NamedTuple):
    """What :func:`fit_project_out` writes, shapes in the region's pixels."""

    shape: np.ndarray         # (N, 2) where the fit ended
    regressed: np.ndarray     # (N, 2) the start after the start regression
    c: np.ndarray             # (n,) the finest level's coordinates
    n_iter: np.ndarray        # (L,) int64
    status: np.ndarray        # (L,) int64 (STATUS_NAMES)
    costs: np.ndarray         # (L, max_iter)
    trails: np.ndarray        # (L, max_iter, N, 2): each level's shape after every step that moved it
    n_trail: np.ndarray       # (L,) int64: rows of each level's trail
    cost: np.ndarray          # (1,) the final cost
    appearance: np.ndarray    # (m,) float32: the finest level's appearance coordinates


def project_out_levels(algos, ref_scales, eps: float) -> tuple[ProjectOutLevel, ...]:
    """The levels of a project-out fit as :func:`fit_project_out` reads them.

    Parameters
    ----------
    algos : sequence of aam.fitting.algorithms.ProjectOut
        The rule of each level, coarse to fine.
    ref_scales : sequence of float
        Each level's frame scale.
    eps : float
        The convergence threshold (:func:`aam.fitting.criteria.parse_criteria`).
    """
    return tuple(ProjectOutLevel(float(scale), a.d.warp.pixel_vertices, a.d.warp.barycentric, a.d.template,
                                 a.update_and_appearance, a.pull, a.d.geometry, step_limits(eps, a.d.ref_scale))
                 for scale, a in zip(ref_scales, algos))


def fit_single_start(levels: tuple[ProjectOutLevel, ...], regression: RegressionForm, mean: np.ndarray,
                     features: str, gray: np.ndarray, origin: np.ndarray, block: int, start: np.ndarray,
                     max_iter: int, keep_history: bool):
    """A project-out fit of one start, coarse to fine (:func:`fit_project_out`), in image coordinates.

    Parameters
    ----------
    levels : tuple of ProjectOutLevel
        Coarse to fine (:func:`project_out_levels`).
    regression : RegressionForm
        The start regression on the coarsest level (no stages: none).
    mean : (N, 2) ndarray
        The shape model's mean.
    features : str
    gray, origin, block
        The fit's region (:func:`aam.fitting.views.fit_region`).
    start : (N, 2) ndarray
        In image coordinates.
    max_iter : int
        Per level, as :func:`aam.fitting.criteria.parse_criteria` gives it.
    keep_history : bool

    Returns
    -------
    shape, history, costs, n_iter, status, c, settled
        As :func:`aam.fitting.fitter.fit_levels` returns them.
    """
    n_levels, n, finest = len(levels), len(mean), levels[-1]
    outputs = ProjectOutOutputs(np.empty((n, 2)), np.empty((n, 2)), np.zeros(finest.geometry.scaled_modes.shape[0]),
                                np.zeros(n_levels, np.int64), np.zeros(n_levels, np.int64),
                                np.zeros((n_levels, max_iter)), np.empty((n_levels, max(max_iter, 1), n, 2)),
                                np.zeros(n_levels, np.int64), np.empty(1),
                                np.empty(finest.update.shape[0] - finest.pull.shape[0], np.float32))
    local = (start - origin + 0.5) / block - 0.5
    n_run = fit_project_out(gray, local, mean, (VIEW_PAD, 8.0 / block), features == "igo", levels, regression,
                            max_iter, outputs)
    o = outputs

    def to_image(p):
        return (p + 0.5) * block - 0.5 + origin

    history = []
    if keep_history:
        history = [start.copy()] + ([to_image(o.regressed)] if len(regression.stages) else [])
        for level in range(n_run):
            history += [to_image(p) for p in o.trails[level, :o.n_trail[level]]]
    costs = [v for level in range(n_run) for v in o.costs[level, :o.n_iter[level]]]
    status_name = STATUS_NAMES[o.status[n_run - 1]]
    settled = (o.cost, o.appearance[None].astype(np.float64)) if n_run == n_levels else None
    return to_image(o.shape), history, costs, [int(k) for k in o.n_iter[:n_run]], status_name, o.c[None], settled


# -- compiled kernels -------------------------------------------------------------------

@kernel
def project_out_level(view, vertices, weights, template, update, pull, limits, search, geometry, trail,
                      appearance):
    """Every iteration of a project-out fit of one hypothesis on one level.

    Each iteration is :meth:`aam.fitting.algorithms.ProjectOut.step` (the
    update and the project-out cost in one product), then
    :func:`~aam.fitting.hypotheses.advance_hypotheses`, then the texture at
    the new shape (:func:`~aam.warp.sampling.sample_texture`,
    :func:`~aam.texture_model.normalise_rows`), until the hypothesis stops
    or the iterations run out (the length of the progress' cost table). The
    point it stops at is evaluated too, and the level ends on the
    lowest-cost point (as :meth:`~aam.fitting.hypotheses.Hypotheses.settle`).

    Parameters
    ----------
    view : (H, W, C) float32
        The level's feature image.
    vertices, weights : (P, 3)
        The frame's pixels, as for :func:`~aam.warp.sampling.warp_maps`.
    template, update, pull
        The rule's matrices (:class:`ProjectOutLevel`).
    limits, search, geometry
        As for :func:`~aam.fitting.hypotheses.advance_hypotheses`, with K = 1 and no state.
    trail : (max_iter, N, 2) float64, output
        The shape after every step that moved it.
    appearance : (m,) float32, output
        The appearance coordinates ``A (t - template)`` at the final point.

    Returns
    -------
    n_trail : int
        Rows of `trail` written.
    cost : float
        The final point's cost (its RMS residual after the appearance's best fit).
    """
    point, best, progress = search.current, search.best, search.progress
    shapes, c = point.shapes, point.c
    best_cost, active, updated, costs = progress.best_cost, progress.active, progress.updated, progress.costs
    n_p, dim = pull.shape[0], template.shape[0]
    n_app = update.shape[0] - n_p
    idx = np.zeros(1, np.int64)
    cost = np.empty(1)
    delta = np.empty((1, n_p))
    no_state = np.empty((1, 0))
    raw = np.empty((1, dim), np.float32)
    e = np.empty(dim, np.float32)
    best_appearance = np.zeros(n_app, np.float32)
    out = np.empty(update.shape[0], np.float32)
    n_trail = 0
    for it in range(costs.shape[1] + 1):
        if it > 0:
            if not active[0]:
                break
            if cost[0] < best_cost[0]:                  # advance_hypotheses makes this point the best
                copy_into(best_appearance, out[n_p:])
            advance_hypotheses(idx, cost, delta, no_state, search, limits, geometry)
            if updated[0]:
                copy_into(trail[n_trail], shapes[0])
                n_trail += 1
        sample_texture(view, vertices, weights, shapes[0], raw[0])
        normalise_rows(raw, raw)
        sq = 0.0
        for i in range(dim):
            e[i] = raw[0, i] - template[i]
            sq += np.float64(e[i]) * e[i]
        out[:] = np.dot(update, e)
        ae = 0.0
        for i in range(n_p, out.shape[0]):
            ae += np.float64(out[i]) * out[i]
        for k in range(n_p):
            total = np.float64(out[k])
            for j in range(pull.shape[1]):
                total += pull[k, j] * c[0, j]
            delta[0, k] = total
        cost[0] = np.sqrt(max(sq / dim - ae / dim, 0.0))
    if cost[0] > best_cost[0]:                           # end on the lowest-cost point
        copy_point(point, 0, best, 0)
        copy_into(appearance, best_appearance)
        return n_trail, best_cost[0]
    copy_into(appearance, out[n_p:])
    return n_trail, cost[0]


@kernel
def fit_project_out(gray, start, mean, view_pads, igo, levels, regression, max_iter, outputs):
    """A whole project-out fit of one hypothesis, coarse to fine, in `gray`'s pixels.

    Each level makes its view (:func:`~aam.fitting.views.make_view`), moves
    the coarsest level's start by the start regression when there is one
    (:func:`~aam.start_regression.regress_start`), projects the shape on the
    level's modes from the previous level's coordinates, and runs
    :func:`project_out_level`; the fit stops at a level that diverged.

    Parameters
    ----------
    gray : (H, W) float32
    start : (N, 2) float64
    mean : (N, 2) float64
    view_pads : (float, float)
        The views' margin (:func:`~aam.fitting.views.crop_box`).
    igo : bool
    levels : tuple of ProjectOutLevel
        Coarse to fine.
    regression : RegressionForm
        No stages: no regression.
    max_iter : int
    outputs : ProjectOutOutputs
        All written; each level's trail ends where the level ended.

    Returns
    -------
    int
        The levels run.
    """
    stages, basis, reg_geometry = regression.stages, regression.basis, regression.geometry
    n_points = start.shape[0]
    shape = start.copy()
    c_prev = np.zeros(0)
    n_run = 0
    for li in range(len(levels)):
        level = levels[li]
        geometry = level.geometry
        view, x0, y0, fx, fy = make_view(gray, shape, mean, level.ref_scale, view_pads[0], view_pads[1], igo)
        s0 = np.empty((1, n_points, 2))
        for i in range(n_points):
            s0[0, i, 0] = (shape[i, 0] - x0 + 0.5) * fx - 0.5
            s0[0, i, 1] = (shape[i, 1] - y0 + 0.5) * fy - 0.5
        if li == 0 and len(stages) > 0:
            mean_r, scaled_r, unscaled_r = reg_geometry
            c_r, pose_r = np.zeros((1, scaled_r.shape[0])), np.empty((1, 4))
            project_shapes(s0, np.zeros((1, scaled_r.shape[0])), mean_r, scaled_r, unscaled_r, 2, c_r, pose_r)
            regress_start(view, level.vertices, level.weights, level.template, stages, basis, reg_geometry, c_r,
                          pose_r)
            shapes_of(c_r, pose_r, mean_r, scaled_r, s0)
            for i in range(n_points):
                outputs.regressed[i, 0] = (s0[0, i, 0] + 0.5) / fx - 0.5 + x0
                outputs.regressed[i, 1] = (s0[0, i, 1] + 0.5) / fy - 0.5 + y0
        n_shape, n_p = geometry.scaled_modes.shape[0], level.pull.shape[0]
        c0 = np.zeros((1, n_shape))
        for j in range(min(n_shape, c_prev.shape[0])):
            c0[0, j] = c_prev[j]
        c, pose = np.empty((1, n_shape)), np.empty((1, 4))
        project_shapes(s0, c0, geometry.mean_flat, geometry.scaled_modes, geometry.unscaled_modes, 2, c, pose)
        shapes = np.empty((1, n_points, 2))
        shapes_of(c, pose, geometry.mean_flat, geometry.scaled_modes, shapes)
        state = np.zeros((1, 0))
        current = Point(shapes, c, pose, state)
        status = np.zeros(1, np.int64)
        n_iter = np.zeros(1, np.int64)
        cost_table = np.zeros((1, max_iter))
        progress = Progress(np.full(1, np.inf), np.zeros((1, n_p)), np.ones(1), status, np.ones(1, np.bool_),
                            n_iter, cost_table, np.zeros(1, np.bool_), np.zeros(1, np.int64))
        search = Search(current, Point(shapes.copy(), c.copy(), pose.copy(), state.copy()),
                        Point(shapes.copy(), c.copy(), pose.copy(), state.copy()), progress)
        trail = np.empty((max(max_iter, 1), n_points, 2))
        appearance = np.empty(level.update.shape[0] - n_p, np.float32)
        n_trail, cost = project_out_level(view, level.vertices, level.weights, level.template, level.update,
                                          level.pull, level.limits, search, geometry, trail, appearance)
        for i in range(n_points):
            shape[i, 0] = (shapes[0, i, 0] + 0.5) / fx - 0.5 + x0
            shape[i, 1] = (shapes[0, i, 1] + 0.5) / fy - 0.5 + y0
        for t in range(n_trail):
            for i in range(n_points):
                outputs.trails[li, t, i, 0] = (trail[t, i, 0] + 0.5) / fx - 0.5 + x0
                outputs.trails[li, t, i, 1] = (trail[t, i, 1] + 0.5) / fy - 0.5 + y0
        if n_trail > 0:                      # a level's trail ends where the level ended (its best point)
            copy_into(outputs.trails[li, n_trail - 1], shape)
        outputs.n_trail[li] = n_trail
        outputs.n_iter[li] = n_iter[0]
        outputs.status[li] = status[0]
        for t in range(n_iter[0]):
            outputs.costs[li, t] = cost_table[0, t]
        c_prev = c[0].copy()
        n_run = li + 1
        if li == len(levels) - 1:
            copy_into(outputs.c, c[0])
            outputs.cost[0] = cost
            copy_into(outputs.appearance, appearance)
        if status[0] == 2:
            for j in range(min(outputs.c.shape[0], n_shape)):
                outputs.c[j] = c[0, j]
            break
    copy_into(outputs.shape, shape)
    return n_run
