"""The compiled loop of :mod:`aam.validation`: how many points lie on an image.

A ``c_`` function (no GIL) and a Python function of the same name without
the prefix, which :mod:`aam.validation` exports.
"""

import numpy as np


cdef Py_ssize_t c_points_on_image(const double[:, :] points, double width, double height) noexcept nogil:
    cdef Py_ssize_t count = 0, i
    cdef double x, y
    for i in range(points.shape[0]):
        x = points[i, 0]
        y = points[i, 1]
        if 0.0 <= x <= width - 1.0 and 0.0 <= y <= height - 1.0:
            count += 1
    return count


def points_on_image(points, double width, double height):
    """How many of `points` (N, 2) lie on a `width` x `height` image (pixel centres 0 .. size - 1)."""
    return c_points_on_image(np.asarray(points, dtype=np.float64), width, height)
