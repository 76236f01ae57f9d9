"""The compiled loops of :mod:`aam.fitting.views`: a level's crop box and view.

:func:`c_crop_box` runs without the GIL; :func:`c_make_view` takes it to
allocate the view (its loops run without it). Other compiled loops
``cimport`` them from ``aam.fitting.views_loops``; :mod:`aam.fitting.views`
exports the Python functions of the same names without the prefix.
"""

from libc.math cimport INFINITY, ceil, floor

import numpy as np

from aam.features.igo_loops cimport c_gradient_orientations
from aam.features.resize_loops cimport c_downscale_rows
from aam.geometry_loops cimport c_fitted_scale


cdef void c_crop_box(const double[:, :] points, double pad_sizes, double pad_pixels, Py_ssize_t width,
                     Py_ssize_t height, Py_ssize_t* box) noexcept nogil:
    cdef double lo_x = INFINITY, lo_y = INFINITY, hi_x = -INFINITY, hi_y = -INFINITY, pad
    cdef Py_ssize_t i, x0, y0, x1, y1
    for i in range(points.shape[0]):
        lo_x = min(lo_x, points[i, 0])
        hi_x = max(hi_x, points[i, 0])
        lo_y = min(lo_y, points[i, 1])
        hi_y = max(hi_y, points[i, 1])
    pad = pad_sizes * max(hi_x - lo_x, hi_y - lo_y) + pad_pixels
    x0 = <Py_ssize_t> max(0.0, floor(lo_x - pad))
    y0 = <Py_ssize_t> max(0.0, floor(lo_y - pad))
    x1 = <Py_ssize_t> min(<double> width, ceil(hi_x + pad) + 1.0)
    y1 = <Py_ssize_t> min(<double> height, ceil(hi_y + pad) + 1.0)
    if x1 - x0 < 2 or y1 - y0 < 2:          # (almost) entirely off the image
        x0, y0, x1, y1 = 0, 0, width, height
    box[0] = x0
    box[1] = y0
    box[2] = x1
    box[3] = y1


cdef tuple c_make_view(const float[:, ::1] gray, const double[:, ::1] shape, const double[:, ::1] mean,
                       double ref_scale, double pad_sizes, double pad_pixels, bint igo):
    cdef Py_ssize_t box[4]
    cdef Py_ssize_t h, w, i, x
    cdef double f, fx = 1.0, fy = 1.0
    cdef float[:, ::1] small
    cdef float[:, :, ::1] view
    f = min(1.0, ref_scale / max(c_fitted_scale(mean, shape), 1e-9))
    c_crop_box(shape, pad_sizes, pad_pixels, gray.shape[1], gray.shape[0], box)
    if f >= 0.999:
        array = np.empty((box[3] - box[1], box[2] - box[0]), np.float32)
        small = array
        for i in range(small.shape[0]):
            for x in range(small.shape[1]):
                small[i, x] = gray[box[1] + i, box[0] + x]
    else:
        array, fx, fy = c_downscale_rows(gray[box[1]:box[3]], box[0], box[2] - box[0], f)
        small = array
    h, w = small.shape[0], small.shape[1]
    if igo:
        out = np.empty((h, w, 2), np.float32)
        view = out
        with nogil:
            c_gradient_orientations(small, view)
    else:
        out = array.reshape(h, w, 1)
    return out, box[0], box[1], fx, fy


def crop_box(points, double pad_sizes, double pad_pixels, Py_ssize_t width, Py_ssize_t height):
    """``(x0, y0, x1, y1)``: the bounding box of `points` grown by `pad_sizes` times its
    larger side plus `pad_pixels`, clipped to a `width` x `height` image; the whole image
    when less than 2 x 2 pixels of the box are on it."""
    cdef Py_ssize_t box[4]
    c_crop_box(np.asarray(points, dtype=np.float64), pad_sizes, pad_pixels, width, height, box)
    return box[0], box[1], box[2], box[3]


def make_view(gray, shape, mean, double ref_scale, double pad_sizes, double pad_pixels, bint igo):
    """A level's view of `gray` around `shape`: cropped, downscaled so the face's scale is at
    most `ref_scale` (the frame's), and as IGO features when `igo`.

    Parameters
    ----------
    gray : (H, W) float32
    shape : (N, 2) float64, in `gray`'s pixels
    mean : (N, 2) float64
        The model's mean shape (the face's scale is that of the similarity from it).
    ref_scale, pad_sizes, pad_pixels : float
        The frame's scale; the crop's margin (:func:`crop_box`).
    igo : bool

    Returns
    -------
    view : (h, w, C) float32
        C = 2 with `igo`, else 1 (the gray levels).
    x0, y0 : int
        The crop's corner in `gray`.
    fx, fy : float
        The factors applied: point ``p`` of `gray` is ``(p - (x0, y0) + 0.5) * (fx, fy) - 0.5`` in the view.
    """
    return c_make_view(np.ascontiguousarray(gray, dtype=np.float32), np.ascontiguousarray(shape, dtype=np.float64),
                       np.ascontiguousarray(mean, dtype=np.float64), ref_scale, pad_sizes, pad_pixels, igo)
