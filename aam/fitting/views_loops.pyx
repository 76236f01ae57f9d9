"""The compiled loops of :mod:`aam.fitting.views`: a level's crop box and view, and the start views.

:func:`c_crop_box` runs without the GIL; :func:`c_make_view` takes it to
allocate the view (its loops run without it), :func:`make_start_views` to
allocate every view of its starts, made without it. Other compiled loops
``cimport`` them from ``aam.fitting.views_loops``; :mod:`aam.fitting.views`
exports the Python functions of the same names without the prefix.
"""

from libc.math cimport INFINITY, ceil, floor, rint
from libc.stdlib cimport free, malloc

import numpy as np

from aam.features.igo_loops cimport c_gradient_orientations
from aam.features.resize_loops cimport c_area_resize, c_block_average_float, c_downscale_rows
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


cdef struct StartPlan:
    Py_ssize_t region[4]        # the fit's region (a box of the image) and its block k
    Py_ssize_t k, rh, rw
    Py_ssize_t view[4]          # the coarsest level's crop box, in the region's pixels
    Py_ssize_t k2, th, tw       # its block reduction (k2 >= 2) or copy (k2 = 0), to th x tw
    Py_ssize_t sh, sw           # the view's size, after the area resize (when not th x tw)
    double f, fx, fy


cdef bint c_plan_start(const double[:, ::1] start, const double[:, ::1] mean, double fine_scale,
                       double coarse_scale, double region_pad, double view_pad, Py_ssize_t width,
                       Py_ssize_t height, double[:, ::1] local, StartPlan* plan) noexcept nogil:
    """The sizes :func:`make_start_views` makes of one start (as ``fit_region`` and ``level_view`` do);
    False when its region is smaller than 2 x 2."""
    cdef Py_ssize_t i, h, w, k
    cdef double blocks
    c_crop_box(start, region_pad, 16.0, width, height, plan.region)
    blocks = floor(c_fitted_scale(mean, start) / fine_scale + 1e-9)
    k = <Py_ssize_t> blocks if blocks < 1e9 else 1000000000    # (then bounded by the region's size)
    k = max(1, min(k, (plan.region[2] - plan.region[0]) // 2, (plan.region[3] - plan.region[1]) // 2))
    plan.k = k
    if k <= 1:
        plan.rh, plan.rw = plan.region[3] - plan.region[1], plan.region[2] - plan.region[0]
    else:
        plan.rh, plan.rw = (plan.region[3] - plan.region[1]) // k, (plan.region[2] - plan.region[0]) // k
    if plan.rh < 2 or plan.rw < 2:
        return False
    for i in range(start.shape[0]):
        local[i, 0] = (start[i, 0] - <double> plan.region[0] + 0.5) / <double> k - 0.5
        local[i, 1] = (start[i, 1] - <double> plan.region[1] + 0.5) / <double> k - 0.5
    plan.f = min(1.0, coarse_scale / max(c_fitted_scale(mean, local), 1e-9))
    c_crop_box(local, view_pad, 8.0 / <double> k, plan.rw, plan.rh, plan.view)
    h, w = plan.view[3] - plan.view[1], plan.view[2] - plan.view[0]
    plan.k2, plan.fx, plan.fy = 0, 1.0, 1.0
    if plan.f >= 0.999:
        plan.th, plan.tw, plan.sh, plan.sw = h, w, h, w
        return True
    k = <Py_ssize_t> floor(1.0 / plan.f + 1e-9)
    if k >= 2 and h >= 2 * k and w >= 2 * k:
        h, w = h // k * k, w // k * k
        plan.k2, plan.th, plan.tw = k, h // k, w // k
    else:
        plan.th, plan.tw = h, w
    plan.sw = max(2, <Py_ssize_t> rint(w * plan.f))
    plan.sh = max(2, <Py_ssize_t> rint(h * plan.f))
    plan.fx, plan.fy = <double> plan.sw / w, <double> plan.sh / h
    return True


cdef void c_fill_start(const float[:, ::1] gray, float scale, StartPlan* plan, float[:, ::1] region,
                       float[:, ::1] reduced, float[:, ::1] small, float[:, :, ::1] view, bint igo) noexcept nogil:
    """One start's view (`plan`'s), through its buffers: the region, the block-reduced crop, the gray
    view, and the IGO view (when `igo`)."""
    cdef Py_ssize_t i, x
    cdef Py_ssize_t* b = plan.region
    cdef Py_ssize_t* v = plan.view
    if plan.k <= 1:
        for i in range(plan.rh):
            for x in range(plan.rw):
                region[i, x] = gray[b[1] + i, b[0] + x] / scale if scale != 1.0 else gray[b[1] + i, b[0] + x]
    else:
        c_block_average_float(gray[b[1]:b[3]], b[0], plan.k, 1.0 / scale, region)
    if plan.f >= 0.999 or plan.k2 == 0:
        for i in range(plan.th):
            for x in range(plan.tw):
                reduced[i, x] = region[v[1] + i, v[0] + x]
    else:
        c_block_average_float(region[v[1]:v[3]], v[0], plan.k2, 1.0, reduced)
    if plan.sh != plan.th or plan.sw != plan.tw:
        c_area_resize(reduced, small)
    else:
        for i in range(plan.sh):
            for x in range(plan.sw):
                small[i, x] = reduced[i, x]
    if igo:
        c_gradient_orientations(small, view)


def make_start_views(const float[:, ::1] gray, double scale, starts, mean, double fine_scale, double coarse_scale,
                     double region_pad, double view_pad, bint igo):
    """The coarsest level's view a fit makes from each start, as :func:`aam.fitting.views.fit_region` then
    :func:`make_view` make it, without the GIL but to allocate: ``(view, x0, y0, rx0, ry0, k, fx, fy)``
    (the view's crop corner in the region, the region's corner in the image, its block, the view's
    factors; :func:`aam.fitting.views.start_views` turns them into offsets), or None for a start whose
    region is smaller than 2 x 2.

    Parameters
    ----------
    gray : (H, W) float32
        The image's gray channel as float32 (integer levels converted exactly), finite.
    scale : float
        257.0 for levels that were uint16 (divided to [0, 255]), else 1.0.
    starts : (K, N, 2) float64
    mean : (N, 2) float64
    fine_scale, coarse_scale : float
        The finest level's and the coarsest level's frame scales.
    region_pad, view_pad : float
        ``VIEW_PAD + FIT_SLACK`` and ``VIEW_PAD``, in face sizes.
    igo : bool
    """
    cdef const double[:, :, ::1] s = np.ascontiguousarray(starts, dtype=np.float64)
    cdef const double[:, ::1] m = np.ascontiguousarray(mean, dtype=np.float64)
    cdef Py_ssize_t n = s.shape[0], j
    cdef double[:, ::1] local = np.empty((s.shape[1], 2))
    cdef StartPlan* plans = <StartPlan*> malloc(max(n, 1) * sizeof(StartPlan))
    cdef bint* fine = <bint*> malloc(max(n, 1) * sizeof(bint))
    cdef float[:, ::1] region, reduced, small
    cdef float[:, :, ::1] view
    cdef float s32 = <float> scale
    if plans == NULL or fine == NULL:
        free(plans)
        free(fine)
        raise MemoryError()
    try:
        with nogil:
            for j in range(n):
                fine[j] = c_plan_start(s[j], m, fine_scale, coarse_scale, region_pad, view_pad, gray.shape[1],
                                       gray.shape[0], local, &plans[j])
        buffers = []
        for j in range(n):
            if not fine[j]:
                buffers.append(None)
                continue
            p = &plans[j]
            small_array = np.empty((p.sh, p.sw), np.float32)
            buffers.append((np.empty((p.rh, p.rw), np.float32), np.empty((p.th, p.tw), np.float32), small_array,
                            np.empty((p.sh, p.sw, 2), np.float32) if igo else small_array.reshape(p.sh, p.sw, 1)))
        for j in range(n):              # (each start's buffers taken with the GIL, filled without it)
            if buffers[j] is None:
                continue
            region, reduced, small, view = buffers[j]
            with nogil:
                c_fill_start(gray, s32, &plans[j], region, reduced, small, view, igo)
        return [None if buffers[j] is None else
                (buffers[j][3], plans[j].view[0], plans[j].view[1], plans[j].region[0], plans[j].region[1],
                 plans[j].k, plans[j].fx, plans[j].fy) for j in range(n)]
    finally:
        free(plans)
        free(fine)
