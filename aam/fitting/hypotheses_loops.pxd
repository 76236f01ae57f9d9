# The compiled step bookkeeping of aam.fitting.hypotheses, for other compiled loops to cimport.

from libc.stdint cimport int64_t
from numpy cimport npy_bool


cdef class PointArrays:
    """A :class:`~aam.fitting.hypotheses.Point` as the compiled loops read it."""
    cdef double[:, :, ::1] shapes
    cdef double[:, ::1] c
    cdef double[:, ::1] pose
    cdef double[:, ::1] state


cdef class ProgressArrays:
    """A :class:`~aam.fitting.hypotheses.Progress` as the compiled loops read it."""
    cdef double[::1] best_cost
    cdef double[:, ::1] last_delta
    cdef double[::1] step_length
    cdef int64_t[::1] status
    cdef npy_bool[::1] active
    cdef int64_t[::1] n_iter
    cdef double[:, ::1] costs
    cdef npy_bool[::1] updated
    cdef int64_t[::1] stalled


cdef class GeometryArrays:
    """A :class:`~aam.fitting.algorithms.StepGeometry` as the compiled loops read it."""
    cdef const double[:, ::1] basis
    cdef const int64_t[::1] affine_ptr
    cdef const int64_t[::1] affine_rows
    cdef const double[::1] affine_values
    cdef const double[::1] mean_flat
    cdef const double[:, ::1] scaled_modes
    cdef const double[:, ::1] unscaled_modes


cdef class StepScratch:
    """The work arrays of one step: the step, the composed shape, its coordinates, pose, motion."""
    cdef double[:, ::1] step
    cdef double[:, :, ::1] new
    cdef double[:, ::1] c_new
    cdef double[:, ::1] pose_new
    cdef double[::1] moved


cdef struct Limits:
    double tolerance
    double eps
    double ref_scale
    double max_coord
    double clip
    double gain
    double patience


cdef PointArrays point_arrays(point)
cdef ProgressArrays progress_arrays(progress)
cdef GeometryArrays geometry_arrays(geometry)
cdef StepScratch step_scratch(Py_ssize_t n_params, Py_ssize_t n_points, Py_ssize_t n_shape)
cdef Limits as_limits(limits) except *
cdef void c_copy_point(PointArrays dst, Py_ssize_t i, PointArrays src, Py_ssize_t j) noexcept nogil
cdef void c_copy_into(double* dst, const double* src, Py_ssize_t n) noexcept nogil
cdef bint c_all_finite(const double* a, Py_ssize_t n) noexcept nogil
cdef void c_mean_distances(const double[:, :, ::1] a, const double[:, :, ::1] b, double[::1] out) noexcept nogil
cdef void c_advance_hypotheses(const int64_t[::1] idx, const double[::1] cost, const double[:, ::1] delta,
                               const double[:, ::1] new_state, PointArrays point, PointArrays best,
                               PointArrays base, ProgressArrays progress, Limits limits, GeometryArrays geometry,
                               StepScratch scratch) noexcept nogil
