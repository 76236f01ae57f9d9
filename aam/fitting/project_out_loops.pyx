"""The compiled loops of :mod:`aam.fitting.project_out`: a single-start project-out fit, every level.

:func:`c_project_out_level` runs one level's iterations without the GIL;
:func:`fit_project_out` takes it only to allocate each fit's work arrays
and each level's view (:func:`~aam.fitting.views.make_view`), once per
level. The update's product is a plain loop the compiler vectorises (a BLAS
``sgemv`` from SciPy would cost every process the import of scipy.linalg).
The levels and regression a fitter keeps are read once into extension types
and remembered (by identity).
"""

from libc.math cimport INFINITY, sqrt
from libc.stdint cimport int64_t
from numpy cimport npy_bool

import numpy as np

from aam.fitting.hypotheses_loops cimport (GeometryArrays, Limits, PointArrays, ProgressArrays, StepScratch,
                                           as_limits, c_advance_hypotheses, c_copy_into, c_copy_point,
                                           geometry_arrays, point_arrays, progress_arrays, step_scratch)
from aam.fitting.views_loops cimport c_make_view
from aam.shape_model_loops cimport c_project_shapes, c_shapes_of
from aam.start_regression_loops cimport c_regress_start
from aam.texture_model_loops cimport c_normalise_rows
from aam.warp.sampling_loops cimport c_sample_texture


cdef class LevelArrays:
    """A :class:`~aam.fitting.project_out.ProjectOutLevel` as the compiled loops read it."""
    cdef double ref_scale
    cdef const int64_t[:, ::1] vertices
    cdef const double[:, ::1] weights
    cdef const float[::1] template
    cdef const float[:, ::1] update
    cdef const double[:, ::1] pull
    cdef GeometryArrays geometry
    cdef Limits limits


cdef class LevelScratch:
    """The work arrays of :func:`c_project_out_level`."""
    cdef int64_t[::1] idx
    cdef double[::1] cost
    cdef double[:, ::1] delta
    cdef double[:, ::1] no_state
    cdef float[:, ::1] raw
    cdef float[::1] e
    cdef float[::1] best_appearance
    cdef float[::1] out


cdef class FitArrays:
    """A fitter's project-out levels and start regression, read once (:func:`fit_project_out`)."""
    cdef tuple levels                       # of LevelArrays
    cdef const float[:, :, ::1] stages
    cdef const double[:, ::1] basis
    cdef const double[::1] reg_mean_flat
    cdef const double[:, ::1] reg_scaled_modes
    cdef const double[:, ::1] reg_unscaled_modes
    cdef Py_ssize_t width, dim, rows         # the largest row of coordinates, texture, update output


cdef LevelArrays level_arrays(level):
    cdef LevelArrays a = LevelArrays.__new__(LevelArrays)
    ref_scale, vertices, weights, template, update, pull, geometry, limits = level
    a.ref_scale = ref_scale
    a.vertices = np.ascontiguousarray(vertices, dtype=np.int64)
    a.weights = np.ascontiguousarray(weights, dtype=np.float64)
    a.template = np.ascontiguousarray(template, dtype=np.float32)
    a.update = np.ascontiguousarray(update, dtype=np.float32)
    a.pull = np.ascontiguousarray(pull, dtype=np.float64)
    a.geometry = geometry_arrays(geometry)
    a.limits = as_limits(limits)
    return a


_prepared = {}       # (id(levels), id(regression)) -> (levels, regression, FitArrays)


cdef FitArrays fit_arrays(levels, regression):
    cdef FitArrays f
    cdef LevelArrays a
    key = (id(levels), id(regression))
    known = _prepared.get(key)
    if known is not None and known[0] is levels and known[1] is regression:
        return known[2]
    f = FitArrays.__new__(FitArrays)
    f.levels = tuple(level_arrays(level) for level in levels)
    stages, basis, (mean_flat, scaled_modes, unscaled_modes) = regression
    f.stages = np.ascontiguousarray(stages, dtype=np.float32)
    f.basis = np.ascontiguousarray(basis, dtype=np.float64)
    f.reg_mean_flat = np.ascontiguousarray(mean_flat, dtype=np.float64)
    f.reg_scaled_modes = np.ascontiguousarray(scaled_modes, dtype=np.float64)
    f.reg_unscaled_modes = np.ascontiguousarray(unscaled_modes, dtype=np.float64)
    f.width, f.dim, f.rows = 4, 1, 1
    f.width = max(f.width, f.reg_scaled_modes.shape[0])
    for a in f.levels:
        f.width = max(f.width, a.pull.shape[0], a.pull.shape[1])
        f.dim = max(f.dim, a.template.shape[0])
        f.rows = max(f.rows, a.update.shape[0])
    if len(_prepared) >= 16:
        _prepared.clear()
    _prepared[key] = (levels, regression, f)
    return f


DEF LANES = 16      # partial sums: independent chains, so the float64 sum runs at full width


cdef inline double _square_sum(const float* x, Py_ssize_t n) noexcept nogil:
    """``sum(x ** 2)`` in float64, in LANES partial sums."""
    cdef Py_ssize_t n_full = n - n % LANES, i, j
    cdef double total = 0.0, v
    cdef double part[LANES]
    for j in range(LANES):
        part[j] = 0.0
    for i in range(0, n_full, LANES):
        for j in range(LANES):
            v = x[i + j]
            part[j] += v * v
    for j in range(LANES):
        total += part[j]
    for i in range(n_full, n):
        v = x[i]
        total += v * v
    return total


cdef Py_ssize_t c_project_out_level(const float[:, :, ::1] view, LevelArrays level, PointArrays point,
                                    PointArrays best, PointArrays base, ProgressArrays progress,
                                    StepScratch step, LevelScratch s, double[:, :, ::1] trail,
                                    float[::1] appearance, double* final_cost) noexcept nogil:
    """Every iteration of a project-out fit of one hypothesis on one level (:func:`project_out_level`);
    the rows of `trail` written, the final cost into `final_cost`."""
    cdef Py_ssize_t n_p = level.pull.shape[0], dim = level.template.shape[0], n_rows = level.update.shape[0]
    cdef Py_ssize_t n_app = n_rows - n_p, n_trail = 0, it, i, k, j, n_points = point.shapes.shape[1]
    cdef const float* row
    cdef const float* e = &s.e[0]
    cdef float acc
    cdef double sq, ae, total
    for i in range(n_app):
        s.best_appearance[i] = 0.0
    s.idx[0] = 0
    for it in range(progress.costs.shape[1] + 1):
        if it > 0:
            if not progress.active[0]:
                break
            if s.cost[0] < progress.best_cost[0]:       # advance_hypotheses makes this point the best
                for i in range(n_app):
                    s.best_appearance[i] = s.out[n_p + i]
            c_advance_hypotheses(s.idx, s.cost, s.delta, s.no_state, point, best, base, progress, level.limits,
                                 level.geometry, step)
            if progress.updated[0]:
                c_copy_into(&trail[n_trail, 0, 0], &point.shapes[0, 0, 0], 2 * n_points)
                n_trail += 1
        c_sample_texture(view, level.vertices, level.weights, point.shapes[0], s.raw[0])
        c_normalise_rows(s.raw, s.raw)
        for i in range(dim):
            s.e[i] = s.raw[0, i] - level.template[i]
        sq = _square_sum(&s.e[0], dim)
        # out = update e, update (n_rows, dim): one dot product per row
        for k in range(n_rows):
            row = &level.update[k, 0]
            acc = 0.0
            for i in range(dim):
                acc += row[i] * e[i]
            s.out[k] = acc
        ae = 0.0
        for i in range(n_p, n_rows):
            ae += <double> s.out[i] * s.out[i]
        for k in range(n_p):
            total = s.out[k]
            for j in range(level.pull.shape[1]):
                total += level.pull[k, j] * point.c[0, j]
            s.delta[0, k] = total
        s.cost[0] = sqrt(max(sq / dim - ae / dim, 0.0))
    if s.cost[0] > progress.best_cost[0]:                  # end on the lowest-cost point
        c_copy_point(point, 0, best, 0)
        for i in range(n_app):
            appearance[i] = s.best_appearance[i]
        final_cost[0] = progress.best_cost[0]
        return n_trail
    for i in range(n_app):
        appearance[i] = s.out[n_p + i]
    final_cost[0] = s.cost[0]
    return n_trail


cdef LevelScratch level_scratch(Py_ssize_t n_params, Py_ssize_t dim, Py_ssize_t n_rows):
    cdef LevelScratch s = LevelScratch.__new__(LevelScratch)
    cdef double[:, ::1] d = np.zeros((2, max(n_params, 1)))
    cdef float[:, ::1] f = np.zeros((3, max(dim, n_rows)), np.float32)
    s.idx = np.zeros(1, np.int64)
    s.cost = d[0, :1]
    s.delta = d[1:2, :n_params]
    s.no_state = d[0:1, :0]
    s.raw = f[0:1, :dim]
    s.e = f[1, :dim]
    s.out = f[2, :n_rows]
    s.best_appearance = np.zeros(n_rows - n_params, np.float32)
    return s


def project_out_level(const float[:, :, ::1] view, vertices, weights, template, update, pull, limits, search,
                      geometry, double[:, :, ::1] trail, float[::1] appearance):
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
        The rule's matrices (:class:`~aam.fitting.project_out.ProjectOutLevel`).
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
    cdef LevelArrays level = level_arrays((0.0, vertices, weights, template, update, pull, geometry, limits))
    current, best, base, progress = search
    cdef PointArrays point = point_arrays(current)
    cdef double cost = 0.0
    cdef Py_ssize_t n_p = level.pull.shape[0], n_trail
    cdef StepScratch step = step_scratch(n_p, point.shapes.shape[1], point.c.shape[1])
    cdef LevelScratch s = level_scratch(n_p, level.template.shape[0], level.update.shape[0])
    cdef PointArrays best_a = point_arrays(best), base_a = point_arrays(base)
    cdef ProgressArrays progress_a = progress_arrays(progress)
    with nogil:
        n_trail = c_project_out_level(view, level, point, best_a, base_a, progress_a, step, s, trail, appearance,
                                      &cost)
    return n_trail, cost


cdef inline void to_region(const double[:, ::1] src, double[:, ::1] dst, double x0, double y0, double fx,
                           double fy) noexcept nogil:
    """A shape of a level's view back in the fit region's pixels."""
    cdef Py_ssize_t i
    for i in range(src.shape[0]):
        dst[i, 0] = (src[i, 0] + 0.5) / fx - 0.5 + x0
        dst[i, 1] = (src[i, 1] + 0.5) / fy - 0.5 + y0


def fit_project_out(gray_array, start_array, mean_array, view_pads, bint igo, levels, regression,
                    Py_ssize_t max_iter, outputs):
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
    cdef const float[:, ::1] gray = np.ascontiguousarray(gray_array, dtype=np.float32)
    cdef const double[:, ::1] start = np.ascontiguousarray(start_array, dtype=np.float64)
    cdef const double[:, ::1] mean = np.ascontiguousarray(mean_array, dtype=np.float64)
    cdef FitArrays fit = fit_arrays(levels, regression)
    cdef LevelArrays level
    cdef double pad_sizes = view_pads[0], pad_pixels = view_pads[1], fx, fy, cost = 0.0
    cdef Py_ssize_t n_points = start.shape[0], width = fit.width, n_levels = len(fit.levels), li, i, j, t
    cdef Py_ssize_t n_shape, n_p, n_r = fit.reg_scaled_modes.shape[0], n_prev = 0, n_run = 0, n_trail, x0, y0
    cdef Py_ssize_t n_stages = fit.stages.shape[0], n_iter_max = max(max_iter, 1)
    # the outputs
    cdef double[:, ::1] out_shape = outputs.shape
    cdef double[:, ::1] out_regressed = outputs.regressed
    cdef double[::1] out_c = outputs.c
    cdef int64_t[::1] out_n_iter = outputs.n_iter
    cdef int64_t[::1] out_status = outputs.status
    cdef double[:, ::1] out_costs = outputs.costs
    cdef double[:, :, :, ::1] out_trails = outputs.trails
    cdef int64_t[::1] out_n_trail = outputs.n_trail
    cdef double[::1] out_cost = outputs.cost
    cdef float[::1] out_appearance = outputs.appearance
    # the work arrays of every level, sized for the largest
    cdef double[:, ::1] rows = np.zeros((16, max(width, max_iter, 1)))
    cdef double[:, :, ::1] points = np.empty((7, n_points, 2))
    cdef double[:, :, ::1] trail = np.empty((n_iter_max, n_points, 2))
    cdef int64_t[:, ::1] counts = np.zeros((3, 1), np.int64)
    cdef npy_bool[:, ::1] flags = np.zeros((2, 1), np.bool_)
    cdef float[:, ::1] appearance = np.zeros((1, fit.rows), np.float32)
    cdef double[:, ::1] shape = points[0]
    cdef double[:, ::1] c_prev = rows[14:15]
    cdef PointArrays point = PointArrays.__new__(PointArrays)
    cdef PointArrays best = PointArrays.__new__(PointArrays)
    cdef PointArrays base = PointArrays.__new__(PointArrays)
    cdef ProgressArrays progress = ProgressArrays.__new__(ProgressArrays)
    cdef StepScratch step = StepScratch.__new__(StepScratch)
    cdef LevelScratch scratch
    cdef float[:, :, ::1] view
    cdef double[:, ::1] c_r = rows[8:9, :n_r]
    cdef double[:, ::1] pose_r = rows[9:10, :4]
    cdef double[:, ::1] c_new_r = rows[10:11, :n_r]
    cdef double[:, ::1] c0
    cdef float[:, ::1] raw_r
    c_copy_into(&shape[0, 0], &start[0, 0], 2 * n_points)
    for li in range(n_levels):
        level = fit.levels[li]
        n_shape = level.pull.shape[1]
        n_p = level.pull.shape[0]
        view_array, x0, y0, fx, fy = c_make_view(gray, shape, mean, level.ref_scale, pad_sizes, pad_pixels, igo)
        view = view_array
        scratch = level_scratch(n_p, level.template.shape[0], level.update.shape[0])
        point.shapes, best.shapes, base.shapes = points[1:2], points[2:3], points[3:4]
        point.c, best.c, base.c = rows[0:1, :n_shape], rows[1:2, :n_shape], rows[2:3, :n_shape]
        point.pose, best.pose, base.pose = rows[3:4, :4], rows[4:5, :4], rows[5:6, :4]
        point.state = best.state = base.state = rows[0:1, :0]
        progress.best_cost = rows[6, 0:1]
        progress.step_length = rows[6, 1:2]
        progress.last_delta = rows[7:8, :n_p]
        progress.costs = rows[11:12, :max_iter]
        progress.status, progress.n_iter, progress.stalled = counts[0], counts[1], counts[2]
        progress.active, progress.updated = flags[0], flags[1]
        step.step = rows[12:13, :n_p]
        step.c_new = rows[13:14, :n_shape]
        step.pose_new = rows[15:16, :4]
        step.moved = rows[6, 2:3]
        step.new = points[4:5]
        with nogil:
            for i in range(n_points):
                points[5, i, 0] = (shape[i, 0] - x0 + 0.5) * fx - 0.5
                points[5, i, 1] = (shape[i, 1] - y0 + 0.5) * fy - 0.5
        if li == 0 and n_stages > 0:
            raw_r = np.empty((1, level.template.shape[0]), np.float32)
            with nogil:
                for j in range(n_r):
                    c_new_r[0, j] = 0.0
                c_project_shapes(points[5:6], c_new_r, fit.reg_mean_flat, fit.reg_scaled_modes,
                                 fit.reg_unscaled_modes, 2, c_r, pose_r)
                c_regress_start(view, level.vertices, level.weights, level.template, fit.stages, fit.basis,
                                fit.reg_mean_flat, fit.reg_scaled_modes, fit.reg_unscaled_modes, c_r, pose_r,
                                points[6:7], raw_r, c_new_r)
                c_shapes_of(c_r, pose_r, fit.reg_mean_flat, fit.reg_scaled_modes, points[5:6])
                to_region(points[5], out_regressed, x0, y0, fx, fy)
        c0 = rows[10:11, :n_shape]
        with nogil:
            for j in range(n_shape):
                c0[0, j] = c_prev[0, j] if j < n_prev else 0.0
            c_project_shapes(points[5:6], c0, level.geometry.mean_flat, level.geometry.scaled_modes,
                             level.geometry.unscaled_modes, 2, point.c, point.pose)
            c_shapes_of(point.c, point.pose, level.geometry.mean_flat, level.geometry.scaled_modes, point.shapes)
            c_copy_point(best, 0, point, 0)
            c_copy_point(base, 0, point, 0)
            progress.best_cost[0] = INFINITY
            progress.step_length[0] = 1.0
            for j in range(n_p):
                progress.last_delta[0, j] = 0.0
            for t in range(max_iter):
                progress.costs[0, t] = 0.0
            progress.status[0] = progress.n_iter[0] = progress.stalled[0] = 0
            progress.active[0] = True
            progress.updated[0] = False
            n_trail = c_project_out_level(view, level, point, best, base, progress, step, scratch, trail,
                                          appearance[0], &cost)
            to_region(point.shapes[0], shape, x0, y0, fx, fy)
            for t in range(n_trail):
                to_region(trail[t], out_trails[li, t], x0, y0, fx, fy)
            if n_trail > 0:                  # a level's trail ends where the level ended (its best point)
                c_copy_into(&out_trails[li, n_trail - 1, 0, 0], &shape[0, 0], 2 * n_points)
            out_n_trail[li] = n_trail
            out_n_iter[li] = progress.n_iter[0]
            out_status[li] = progress.status[0]
            for t in range(progress.n_iter[0]):
                out_costs[li, t] = progress.costs[0, t]
            for j in range(n_shape):
                c_prev[0, j] = point.c[0, j]
            n_prev = n_shape
        n_run = li + 1
        if li == n_levels - 1:
            for j in range(out_c.shape[0]):
                out_c[j] = point.c[0, j]
            out_cost[0] = cost
            for j in range(out_appearance.shape[0]):
                out_appearance[j] = appearance[0, j]
        if progress.status[0] == 2:
            for j in range(min(out_c.shape[0], n_shape)):
                out_c[j] = point.c[0, j]
            break
    c_copy_into(&out_shape[0, 0], &shape[0, 0], 2 * n_points)
    return n_run
