"""The compiled loop of :mod:`aam.tracking.motion`: a shape moved once more by its last motion.

:func:`c_extrapolate` (no GIL, for other compiled loops: ``cimport`` it from
``aam.tracking.motion_loops``) and the Python :func:`extrapolate`, which
:mod:`aam.tracking.motion` exports (its example is there).
"""

from libc.math cimport atan2, cos, hypot, isfinite, pow, sin

import numpy as np

from aam.geometry_loops cimport c_fit_weighted_similarity


cdef void c_extrapolate(const double[:, ::1] prev, const double[:, ::1] prev2, const double[::1] ones,
                        double damping, double[:, ::1] out) noexcept nogil:
    """:func:`extrapolate`; `ones` is ``N`` ones (the weights of the similarity fit)."""
    cdef Py_ssize_t i, n = prev.shape[0]
    cdef double a, b, scale, angle, tx, ty, dx, dy
    cdef double c1x = 0.0, c1y = 0.0, c2x = 0.0, c2y = 0.0
    cdef double pose[4]
    c_fit_weighted_similarity(prev2, prev, ones, pose)
    a, b = pose[0], pose[1]
    if not (isfinite(a) and isfinite(b)):
        a, b = 1.0, 0.0
    if damping != 1.0:
        scale, angle = pow(hypot(a, b), damping), damping * atan2(b, a)
        a, b = scale * cos(angle), scale * sin(angle)
    for i in range(n):
        c1x += prev[i, 0]
        c1y += prev[i, 1]
        c2x += prev2[i, 0]
        c2y += prev2[i, 1]
    c1x, c1y, c2x, c2y = c1x / n, c1y / n, c2x / n, c2y / n
    tx, ty = c1x + damping * (c1x - c2x), c1y + damping * (c1y - c2y)
    for i in range(n):
        dx, dy = prev[i, 0] - c1x, prev[i, 1] - c1y
        out[i, 0] = a * dx - b * dy + tx
        out[i, 1] = b * dx + a * dy + ty


def extrapolate(prev, prev2, double damping, double[:, ::1] out):
    """`prev` ``(N, 2)`` moved once more by the similarity from `prev2` to `prev`, raised to the power
    `damping`, about its centroid, into `out` (a float64 ``(N, 2)`` C-contiguous array; a degenerate
    `prev2` moves by the translation alone)."""
    cdef const double[:, ::1] now = np.ascontiguousarray(prev, dtype=np.float64)
    cdef const double[:, ::1] before = np.ascontiguousarray(prev2, dtype=np.float64)
    cdef const double[::1] ones = np.ones(now.shape[0])
    with nogil:
        c_extrapolate(now, before, ones, damping, out)
