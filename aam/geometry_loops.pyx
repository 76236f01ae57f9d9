"""The compiled loops of :mod:`aam.geometry`: least-squares similarity fits of two point sets.

Each loop is a ``c_`` function (no GIL, for other compiled loops: ``cimport``
it from ``aam.geometry_loops``) and a Python function of the same name
without the prefix, which :mod:`aam.geometry` exports (its examples are
there: pytest collects doctests from .py files only).
"""

from libc.math cimport NAN, hypot

import numpy as np


cdef double c_fitted_scale(const double[:, :] source, const double[:, :] target) noexcept nogil:
    cdef Py_ssize_t i, n = source.shape[0]
    cdef double mx = 0.0, my = 0.0, tx = 0.0, ty = 0.0, u, v, x, y, a = 0.0, b = 0.0, norm = 0.0
    if n == 0:
        return 0.0
    for i in range(n):
        mx += source[i, 0]
        my += source[i, 1]
        tx += target[i, 0]
        ty += target[i, 1]
    mx /= n
    my /= n
    tx /= n
    ty /= n
    for i in range(n):
        u = source[i, 0] - mx
        v = source[i, 1] - my
        x = target[i, 0] - tx
        y = target[i, 1] - ty
        a += u * x + v * y
        b += u * y - v * x
        norm += u * u + v * v
    return hypot(a, b) / max(norm, 1e-300)


cdef void c_fit_weighted_similarity(const double[:, :] source, const double[:, :] target,
                                    const double[:] weights, double* pose) noexcept nogil:
    cdef Py_ssize_t i, n = source.shape[0]
    cdef double total = 0.0, sx = 0.0, sy = 0.0, dx = 0.0, dy = 0.0
    cdef double num_a = 0.0, num_b = 0.0, den = 0.0, u, v, x, y, a, b
    for i in range(n):
        total += weights[i]
        sx += weights[i] * source[i, 0]
        sy += weights[i] * source[i, 1]
        dx += weights[i] * target[i, 0]
        dy += weights[i] * target[i, 1]
    sx /= total
    sy /= total
    dx /= total
    dy /= total
    for i in range(n):
        u = source[i, 0] - sx
        v = source[i, 1] - sy
        x = target[i, 0] - dx
        y = target[i, 1] - dy
        num_a += weights[i] * (u * x + v * y)
        num_b += weights[i] * (u * y - v * x)
        den += weights[i] * (u * u + v * v)
    if not den > 1e-300 * total:
        pose[0] = NAN
        pose[1] = NAN
        pose[2] = dx
        pose[3] = dy
        return
    a = num_a / den
    b = num_b / den
    pose[0] = a
    pose[1] = b
    pose[2] = dx - (a * sx - b * sy)
    pose[3] = dy - (b * sx + a * sy)


def fitted_scale(source, target):
    """The scale of the least-squares similarity taking `source` onto `target` ((N, 2) each).

    A degenerate `source` gives 0 (where :func:`aam.geometry.fit_similarity` raises).
    """
    return c_fitted_scale(np.asarray(source, dtype=np.float64), np.asarray(target, dtype=np.float64))


def fit_weighted_similarity(source, target, weights):
    """Weighted least-squares ``(a, b, tx, ty)`` taking `source` onto `target` ((N, 2) each).

    `weights` (N,) need not sum to 1. A degenerate `source` (all the weight
    on one point) gives ``a = b = nan`` and the translation between the
    weighted centroids.
    """
    cdef double pose[4]
    c_fit_weighted_similarity(np.asarray(source, dtype=np.float64), np.asarray(target, dtype=np.float64),
                              np.asarray(weights, dtype=np.float64), pose)
    return pose[0], pose[1], pose[2], pose[3]
