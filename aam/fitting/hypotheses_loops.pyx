"""The compiled loops of :mod:`aam.fitting.hypotheses`: the bookkeeping of one fitting step.

The named tuples of :mod:`aam.fitting.hypotheses` (``Point``, ``Progress``,
``Search``) and :class:`~aam.fitting.algorithms.StepGeometry` are read into
the extension types below (:func:`point_arrays`, ...), which the ``c_``
functions take without the GIL; other compiled loops ``cimport`` both from
``aam.fitting.hypotheses_loops``. The Python functions of the same names
without the prefix are what :mod:`aam.fitting.hypotheses` exports.
"""

from libc.math cimport fabs, hypot, isfinite, sqrt
from libc.stdint cimport int64_t
from libc.string cimport memmove

import numpy as np

from aam.shape_model_loops cimport c_project_shapes, c_shapes_of
from aam.warp.composition_loops cimport c_compose_warps


cdef class PointArrays:
    pass


cdef class ProgressArrays:
    pass


cdef class GeometryArrays:
    pass


cdef class StepScratch:
    pass


cdef PointArrays point_arrays(point):
    cdef PointArrays p = PointArrays.__new__(PointArrays)
    p.shapes, p.c, p.pose, p.state = point
    return p


cdef ProgressArrays progress_arrays(progress):
    cdef ProgressArrays p = ProgressArrays.__new__(ProgressArrays)
    (p.best_cost, p.last_delta, p.step_length, p.status, p.active, p.n_iter, p.costs, p.updated,
     p.stalled) = progress
    return p


_geometries = {}      # id(geometry) -> (geometry, its GeometryArrays): a level's geometry is read once


cdef GeometryArrays geometry_arrays(geometry):
    cdef GeometryArrays g
    known = _geometries.get(id(geometry))
    if known is not None and known[0] is geometry:
        return known[1]
    g = GeometryArrays.__new__(GeometryArrays)
    basis, affine_ptr, affine_rows, affine_values, mean_flat, scaled_modes, unscaled_modes = geometry
    g.basis = np.ascontiguousarray(basis, dtype=np.float64)
    g.affine_ptr = np.ascontiguousarray(affine_ptr, dtype=np.int64)
    g.affine_rows = np.ascontiguousarray(affine_rows, dtype=np.int64)
    g.affine_values = np.ascontiguousarray(affine_values, dtype=np.float64)
    g.mean_flat = np.ascontiguousarray(mean_flat, dtype=np.float64)
    g.scaled_modes = np.ascontiguousarray(scaled_modes, dtype=np.float64)
    g.unscaled_modes = np.ascontiguousarray(unscaled_modes, dtype=np.float64)
    if len(_geometries) >= 64:
        _geometries.clear()
    _geometries[id(geometry)] = (geometry, g)
    return g


cdef StepScratch step_scratch(Py_ssize_t n_params, Py_ssize_t n_points, Py_ssize_t n_shape):
    cdef StepScratch s = StepScratch.__new__(StepScratch)
    cdef double[:, ::1] rows = np.empty((4, max(n_params, n_shape, 4)))
    s.step = rows[0:1, :n_params]
    s.c_new = rows[1:2, :n_shape]
    s.pose_new = rows[2:3, :4]
    s.moved = rows[3, :1]
    s.new = np.empty((1, n_points, 2))
    return s


cdef Limits as_limits(limits) except *:
    cdef Limits out
    out.tolerance, out.eps, out.ref_scale, out.max_coord, out.clip, out.gain, out.patience = limits
    return out


cdef void c_copy_into(double* dst, const double* src, Py_ssize_t n) noexcept nogil:
    if n > 0:
        memmove(dst, src, n * sizeof(double))


cdef void c_copy_point(PointArrays dst, Py_ssize_t i, PointArrays src, Py_ssize_t j) noexcept nogil:
    c_copy_into(&dst.shapes[i, 0, 0], &src.shapes[j, 0, 0], dst.shapes.shape[1] * 2)
    c_copy_into(&dst.c[i, 0], &src.c[j, 0], dst.c.shape[1])
    c_copy_into(&dst.pose[i, 0], &src.pose[j, 0], 4)


cdef bint c_all_finite(const double* a, Py_ssize_t n) noexcept nogil:
    cdef Py_ssize_t k
    for k in range(n):
        if not isfinite(a[k]):
            return False
    return True


cdef void c_mean_distances(const double[:, :, ::1] a, const double[:, :, ::1] b, double[::1] out) noexcept nogil:
    cdef Py_ssize_t k, i
    cdef double total, dx, dy
    for k in range(a.shape[0]):
        total = 0.0
        for i in range(a.shape[1]):
            dx = a[k, i, 0] - b[k, i, 0]
            dy = a[k, i, 1] - b[k, i, 1]
            total += sqrt(dx * dx + dy * dy)
        out[k] = total / a.shape[1]


cdef void c_advance_hypotheses(const int64_t[::1] idx, const double[::1] cost, const double[:, ::1] delta,
                               const double[:, ::1] new_state, PointArrays point, PointArrays best,
                               PointArrays base, ProgressArrays progress, Limits limits, GeometryArrays geometry,
                               StepScratch scratch) noexcept nogil:
    cdef Py_ssize_t n_points = point.shapes.shape[1], n_shape = point.c.shape[1], n_state = point.state.shape[1]
    cdef Py_ssize_t n_p = delta.shape[1], j, i, k
    cdef double scale, largest
    cdef bint bad
    for j in range(idx.shape[0]):
        i = idx[j]
        if cost[j] < progress.best_cost[i] * (1.0 - limits.gain):
            progress.stalled[i] = 0
        else:
            progress.stalled[i] += 1
        if cost[j] > progress.best_cost[i] * (1.0 + limits.tolerance):   # worse: back to the base, half the step
            progress.step_length[i] *= 0.5
            c_copy_point(point, i, base, i)
            c_copy_into(&point.state[i, 0], &base.state[i, 0], n_state)
        else:
            if cost[j] < progress.best_cost[i]:
                progress.best_cost[i] = cost[j]
                c_copy_point(best, i, point, i)
                c_copy_into(&best.state[i, 0], &new_state[j, 0], n_state)
            c_copy_point(base, i, point, i)
            c_copy_into(&base.state[i, 0], &new_state[j, 0], n_state)
            c_copy_into(&point.state[i, 0], &new_state[j, 0], n_state)
            c_copy_into(&progress.last_delta[i, 0], &delta[j, 0], n_p)
            progress.step_length[i] = min(1.0, 2.0 * progress.step_length[i])
        progress.n_iter[i] += 1
        progress.costs[i, progress.n_iter[i] - 1] = cost[j]
        for k in range(n_p):
            scratch.step[0, k] = progress.last_delta[i, k] * progress.step_length[i]
        c_compose_warps(point.shapes[i:i + 1], scratch.step, geometry.basis, geometry.affine_ptr,
                        geometry.affine_rows, geometry.affine_values, scratch.new)
        bad = not c_all_finite(&scratch.new[0, 0, 0], 2 * n_points)
        scale = 0.0
        if not bad:
            c_project_shapes(scratch.new, point.c[i:i + 1], geometry.mean_flat, geometry.scaled_modes,
                             geometry.unscaled_modes, 2, scratch.c_new, scratch.pose_new)
            scale = hypot(scratch.pose_new[0, 0], scratch.pose_new[0, 1])
            largest = 0.0
            for k in range(n_shape):
                largest = max(largest, fabs(scratch.c_new[0, k]))
            bad = (not c_all_finite(&scratch.c_new[0, 0], n_shape) or not scale >= 0.2 * limits.ref_scale
                   or not scale <= 5.0 * limits.ref_scale or largest > limits.max_coord)
        progress.updated[i] = not bad
        if bad:
            progress.status[i] = 2
            progress.active[i] = False
        else:
            for k in range(n_shape):
                scratch.c_new[0, k] = min(max(scratch.c_new[0, k], -limits.clip), limits.clip)
            c_shapes_of(scratch.c_new, scratch.pose_new, geometry.mean_flat, geometry.scaled_modes, scratch.new)
            c_mean_distances(scratch.new, point.shapes[i:i + 1], scratch.moved)
            c_copy_into(&point.shapes[i, 0, 0], &scratch.new[0, 0, 0], 2 * n_points)
            c_copy_into(&point.c[i, 0], &scratch.c_new[0, 0], n_shape)
            c_copy_into(&point.pose[i, 0], &scratch.pose_new[0, 0], 4)
            if scratch.moved[0] * limits.ref_scale / scale < limits.eps:
                progress.status[i] = 1
                progress.active[i] = False
        if progress.step_length[i] < 1.0 / 16 or progress.stalled[i] >= limits.patience:   # the best is a minimum
            c_copy_point(point, i, best, i)
            progress.status[i] = 1
            progress.active[i] = False


def advance_hypotheses(const int64_t[::1] idx, const double[::1] cost, const double[:, ::1] delta,
                       const double[:, ::1] new_state, search, limits, geometry):
    """The bookkeeping of one fitting iteration of the active hypotheses `idx`.

    A hypothesis whose `cost` rose by more than the tolerance goes back to
    its base point with half the step; otherwise its point becomes the base
    (and the best, if lowest) with the new step `delta` and a doubled step
    length (at most 1). Then the step, times its length, is composed with
    the warp (:func:`aam.warp.compose_warps`), projected on the model
    (:func:`aam.shape_model.project_shapes`, two alternations), the
    coordinates clipped to +-`clip`, and the hypothesis stops: diverged (a
    non-finite shape, a scale outside 0.2-5 times the frame's, a coordinate
    beyond `max_coord`), converged (landmarks moved less than `eps` frame
    pixels), or converged at its best point (a step length below 1/16, or
    `patience` costs in a row none of which beat the best by the fraction
    `gain`: it circles its minimum).

    Parameters
    ----------
    idx : (J,) int64
        The active hypotheses, among K.
    cost, delta, new_state : (J,), (J, n_p), (J, S) float64
        What the update rule returned for them (S = 0 for a stateless rule).
    search : aam.fitting.hypotheses.Search
        The hypotheses' points and progress (C-contiguous arrays), updated in place.
    limits : aam.fitting.hypotheses.StepLimits
    geometry : aam.fitting.algorithms.StepGeometry
    """
    current, best, base, progress = search
    cdef PointArrays p = point_arrays(current)
    cdef GeometryArrays g = geometry_arrays(geometry)
    c_advance_hypotheses(idx, cost, delta, new_state, p, point_arrays(best), point_arrays(base),
                         progress_arrays(progress), as_limits(limits), g,
                         step_scratch(delta.shape[1], p.shapes.shape[1], p.c.shape[1]))


def mean_distances(const double[:, :, ::1] a, const double[:, :, ::1] b, double[::1] out):
    """``out[k]`` = mean over points of ``|a[k, i] - b[k, i]|`` for (K, N, 2) point sets (float64,
    C-contiguous)."""
    c_mean_distances(a, b, out)


def copy_into(dst, src):
    """``dst[...] = src`` for two C-contiguous arrays of one size, as one flat copy."""
    np.copyto(np.asarray(dst).reshape(-1), np.asarray(src).reshape(-1))


def copy_point(dst, Py_ssize_t i, src, Py_ssize_t j):
    """Row `i` of the shapes, coordinates and pose of the :class:`~aam.fitting.hypotheses.Point`
    `dst` from row `j` of `src`'s."""
    c_copy_point(point_arrays(dst), i, point_arrays(src), j)


def all_finite(a):
    """Whether every value of the array `a` is finite."""
    return bool(np.isfinite(a).all())
