"""The compiled loops of :mod:`aam.asm.profiles`: sampling directions and strips of gray levels.

Each loop is a ``c_`` function (no GIL, for other compiled loops: ``cimport``
it from ``aam.asm.profiles_loops``; :func:`c_bilinear_replicated` is inline,
in the ``.pxd``) and a Python function of the same name without the prefix,
which :mod:`aam.asm.profiles` exports. An image is float32 (as
:func:`aam.validation.as_gray` gives it) or float64; any other type is read
as float32.
"""

from libc.math cimport hypot

import numpy as np

#: :data:`aam.asm.profiles.TINY`, as the loops use it.
TINY = c_TINY


cdef void c_row_normals(const double[:, ::1] points, double cos_r, double sin_r, const Py_ssize_t[::1] point,
                        const Py_ssize_t[::1] prev, const Py_ssize_t[::1] nxt, Py_ssize_t n_isolated,
                        double* out) noexcept nogil:
    cdef Py_ssize_t r, n_contour = prev.shape[0]
    cdef double nx, ny, size
    for r in range(point.shape[0]):
        if r < n_contour:
            nx = -(points[nxt[r], 1] - points[prev[r], 1])
            ny = points[nxt[r], 0] - points[prev[r], 0]
            size = hypot(nx, ny)
            if size > c_TINY:
                out[2 * r] = nx / size
                out[2 * r + 1] = ny / size
            else:
                out[2 * r] = cos_r
                out[2 * r + 1] = sin_r
        elif r < n_contour + n_isolated:
            out[2 * r] = cos_r
            out[2 * r + 1] = sin_r
        else:
            out[2 * r] = -sin_r
            out[2 * r + 1] = cos_r


cdef void c_sample_strips(const pixel[:, ::1] image, const double[:, ::1] points, const double[:, ::1] normals,
                          Py_ssize_t half, double[:, ::1] out) noexcept nogil:
    cdef Py_ssize_t r, j
    cdef double t
    for r in range(points.shape[0]):
        for j in range(2 * half):
            t = j - (half - 0.5)
            out[r, j] = c_bilinear_replicated(image, points[r, 0] + t * normals[r, 0],
                                              points[r, 1] + t * normals[r, 1])


def image_pixels(image):
    """`image` as a C-contiguous array the loops read: float64 stays float64, anything else becomes float32."""
    image = np.asarray(image)
    return np.ascontiguousarray(image, dtype=np.float64 if image.dtype == np.float64 else np.float32)


def row_normals(points, rotation, point, prev, nxt, n_isolated):
    """Unit sampling direction ``(R, 2)`` of every profile row.

    Contour rows take the normal of the chord between their neighbours (the
    tangent turned by +90 degrees); the isolated points' two rows take the
    pose rotation `rotation` ``(cos, sin)`` and it turned by 90 degrees.
    """
    cdef const Py_ssize_t[::1] rows = np.ascontiguousarray(point, dtype=np.intp)
    cdef double[:, ::1] out = np.empty((rows.shape[0], 2))
    rotation = np.asarray(rotation, dtype=np.float64)
    if rows.shape[0]:
        c_row_normals(np.ascontiguousarray(points, dtype=np.float64), float(rotation[0]), float(rotation[1]), rows,
                      np.ascontiguousarray(prev, dtype=np.intp), np.ascontiguousarray(nxt, dtype=np.intp),
                      n_isolated, &out[0, 0])
    return np.asarray(out)


def bilinear_replicated(image, double x, double y):
    """Bilinear sample of `image` ``(H, W)`` at ``(x, y)``, edges replicated."""
    cdef const float[:, ::1] image32
    cdef const double[:, ::1] image64
    image = image_pixels(image)
    if image.dtype == np.float64:
        image64 = image
        return c_bilinear_replicated(image64, x, y)
    image32 = image
    return c_bilinear_replicated(image32, x, y)


def sample_strips(image, points, normals, Py_ssize_t half):
    """Gray levels at offsets ``-half+1/2 .. half-1/2`` along each row's normal.

    Parameters
    ----------
    image : (H, W) float32 or float64
    points : (R, 2) float64
        The landmark of each row.
    normals : (R, 2) float64
    half : int

    Returns
    -------
    (R, 2 half) float64
    """
    cdef const float[:, ::1] image32
    cdef const double[:, ::1] image64
    cdef const double[:, ::1] at = np.ascontiguousarray(points, dtype=np.float64)
    cdef const double[:, ::1] direction = np.ascontiguousarray(normals, dtype=np.float64)
    cdef double[:, ::1] out = np.empty((at.shape[0], 2 * half))
    image = image_pixels(image)
    if image.dtype == np.float64:
        image64 = image
        with nogil:
            c_sample_strips(image64, at, direction, half, out)
    else:
        image32 = image
        with nogil:
            c_sample_strips(image32, at, direction, half, out)
    return np.asarray(out)
