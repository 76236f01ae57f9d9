"""The compiled loops of :mod:`aam.features.resize`: block averages and area resizes, as ``cv2.INTER_AREA``.

Each loop is a ``c_`` function (for other compiled loops: ``cimport`` it
from ``aam.features.resize_loops``; the loops run without the GIL,
:func:`c_downscale_rows` takes it to allocate its result) and a Python
function of the same name without the prefix, which
:mod:`aam.features.resize` exports.
"""

from libc.math cimport ceil, floor, rint
from libc.stdint cimport int8_t, int16_t, int32_t, int64_t, uint8_t, uint16_t, uint32_t, uint64_t
from libc.stdlib cimport calloc, free, malloc

import numpy as np

ctypedef fused pixel:
    uint8_t
    uint16_t
    float
    double
    int8_t
    int16_t
    int32_t
    int64_t
    uint32_t
    uint64_t


cdef void c_block_average(const pixel[:, ::1] rows, Py_ssize_t x0, Py_ssize_t k, double scale,
                          float[:, ::1] out) noexcept nogil:
    cdef Py_ssize_t height = out.shape[0], width = out.shape[1], n = width * k, i, j, x, dy, dx, b
    cdef float norm = <float> (scale / (k * k)), total
    cdef const pixel* first
    cdef const pixel* row
    cdef float* o
    cdef float* column = <float*> malloc(n * sizeof(float))      # one block row summed down the columns
    if column == NULL:
        return
    for i in range(height):
        first = &rows[i * k, x0]
        for x in range(n):
            column[x] = <float> first[x]
        for dy in range(1, k):
            row = &rows[i * k + dy, x0]
            for x in range(n):
                column[x] += <float> row[x]
        o = &out[i, 0]
        if k == 2:
            for j in range(width):
                b = j * 2
                o[j] = (column[b] + column[b + 1]) * norm
        elif k == 3:
            for j in range(width):
                b = j * 3
                o[j] = (column[b] + column[b + 1] + column[b + 2]) * norm
        elif k == 4:
            for j in range(width):
                b = j * 4
                o[j] = (column[b] + column[b + 1] + column[b + 2] + column[b + 3]) * norm
        else:
            for j in range(width):
                total = 0.0
                for dx in range(k):
                    total += column[j * k + dx]
                o[j] = total * norm
    free(column)


cdef void c_block_average_float(const float[:, ::1] rows, Py_ssize_t x0, Py_ssize_t k, double scale,
                                float[:, ::1] out) noexcept nogil:
    c_block_average(rows, x0, k, scale, out)


cdef Py_ssize_t _area_taps(Py_ssize_t n_src, Py_ssize_t n_out, size_t** index, float** weight) noexcept nogil:
    """Per output pixel, the source pixels its box ``[j s, (j + 1) s)`` (``s = n_src / n_out``)
    overlaps and the overlaps' lengths over ``s``, `taps` of each (returned), into two new
    (n_out, taps) buffers (free both); padded with consecutive indices of weight 0, clipped to
    the last pixel. 0 when out of memory."""
    cdef double scale = <double> n_src / n_out, lo, hi
    cdef Py_ssize_t taps = <Py_ssize_t> ceil(scale) + 1, j, t, i
    index[0] = <size_t*> malloc(n_out * taps * sizeof(size_t))
    weight[0] = <float*> calloc(n_out * taps, sizeof(float))
    if index[0] == NULL or weight[0] == NULL:
        free(index[0])
        free(weight[0])
        return 0
    for j in range(n_out):
        lo = j * scale
        hi = min((j + 1) * scale, <double> n_src)
        i = <Py_ssize_t> floor(lo)
        for t in range(taps):
            index[0][j * taps + t] = <size_t> min(i + t, n_src - 1)
            if i + t < hi:
                weight[0][j * taps + t] = <float> ((min(hi, i + t + 1.0) - max(lo, <double> (i + t))) / scale)
    return taps


cdef void c_area_resize(const float[:, ::1] src, float[:, ::1] out) noexcept nogil:
    cdef Py_ssize_t height = src.shape[0], width = src.shape[1], h = out.shape[0], w = out.shape[1]
    cdef Py_ssize_t i, j, t, x, taps, ytaps
    cdef size_t* xi = NULL
    cdef size_t* yi = NULL
    cdef float* xw = NULL
    cdef float* yw = NULL
    cdef float* line = NULL
    cdef float* o
    cdef const float* row
    cdef float wt, total
    cdef size_t s
    taps = _area_taps(width, w, &xi, &xw)
    ytaps = _area_taps(height, h, &yi, &yw)
    line = <float*> calloc(width + taps, sizeof(float))     # one output row's mix of source rows, zero-padded
    if taps and ytaps and line != NULL:
        for i in range(h):
            for x in range(width):
                line[x] = 0.0
            for t in range(ytaps):
                wt = yw[i * ytaps + t]
                row = &src[yi[i * ytaps + t], 0]
                for x in range(width):
                    line[x] += wt * row[x]
            o = &out[i, 0]
            if taps == 3:
                for j in range(w):
                    s = xi[j * 3]
                    o[j] = xw[j * 3] * line[s] + xw[j * 3 + 1] * line[s + 1] + xw[j * 3 + 2] * line[s + 2]
            else:
                for j in range(w):
                    total = 0.0
                    s = xi[j * taps]
                    for t in range(taps):
                        total += xw[j * taps + t] * line[s + t]
                    o[j] = total
    free(line)
    free(xi)
    free(xw)
    free(yi)
    free(yw)


cdef tuple c_downscale_rows(const float[:, ::1] rows, Py_ssize_t x0, Py_ssize_t width, double factor):
    cdef Py_ssize_t h = rows.shape[0], w = width, k, nw, nh, i, x
    cdef float[:, ::1] image
    cdef float[:, ::1] small
    k = <Py_ssize_t> floor(1.0 / factor + 1e-9)
    if k >= 2 and h >= 2 * k and w >= 2 * k:
        h = h // k * k
        w = w // k * k
        array = np.empty((h // k, w // k), np.float32)
        image = array
        with nogil:
            c_block_average(rows, x0, k, 1.0, image)
    else:
        array = np.empty((h, w), np.float32)
        image = array
        for i in range(h):
            for x in range(w):
                image[i, x] = rows[i, x0 + x]
    nw = max(2, <Py_ssize_t> rint(w * factor))          # rint: half to even, as numpy's round
    nh = max(2, <Py_ssize_t> rint(h * factor))
    if nw != image.shape[1] or nh != image.shape[0]:
        array = np.empty((nh, nw), np.float32)
        small = array
        with nogil:
            c_area_resize(image, small)
    return array, <double> nw / w, <double> nh / h


def block_average(rows, Py_ssize_t x0, Py_ssize_t k, double scale, float[:, ::1] out):
    """Means of `k` x `k` pixel blocks, times `scale`: ``cv2.INTER_AREA`` at 1/k, from any dtype.

    Block ``(i, j)`` covers ``rows[i k : (i + 1) k, x0 + j k : x0 + (j + 1) k]``.
    `rows` is passed whole-width (a C-contiguous slice of rows) and the
    columns are offset by `x0`, which keeps the reads contiguous and
    vectorised (a column slice would not be). Each block row is summed down
    the columns first, then across, unrolled for k = 2, 3, 4. NaN and inf
    propagate.

    Parameters
    ----------
    rows : (H, W) array, C-contiguous, any real dtype; H >= k * out rows
    x0, k : int
    scale : float
    out : (h, w) float32, output; ``x0 + k w <= W``
    """
    rows = np.ascontiguousarray(rows)
    if rows.dtype.kind not in "uif" or rows.dtype.itemsize > 8 or rows.dtype == np.float16:
        rows = rows.astype(np.float32)      # (float16, long double): as the float32 sums read them
    _block_average(rows, x0, k, scale, out)


def _block_average(const pixel[:, ::1] rows, Py_ssize_t x0, Py_ssize_t k, double scale, float[:, ::1] out):
    with nogil:
        c_block_average(rows, x0, k, scale, out)


def area_resize(const float[:, ::1] src, float[:, ::1] out):
    """``cv2.resize(src, out.shape[::-1], interpolation=cv2.INTER_AREA)`` for a reduction (out no larger).

    Each output pixel is the mean of `src` over its box, by exact overlaps
    (the same values as OpenCV's to float rounding); rows are combined
    first (vectorised), then columns, with three taps unrolled for
    reductions of less than 2x.

    Parameters
    ----------
    src : (H, W) float32, C-contiguous
    out : (h, w) float32, output; h <= H, w <= W
    """
    with nogil:
        c_area_resize(src, out)


def downscale_rows(const float[:, ::1] rows, Py_ssize_t x0, Py_ssize_t width, double factor):
    """:func:`aam.features.downscale` of ``rows[:, x0:x0 + width]`` by `factor` (< 1).

    `rows` is C-contiguous float32 (a slice of whole rows). Returns the
    reduced image (a new C-contiguous float32 array) and the per-axis
    factors ``(fx, fy)`` applied.
    """
    return c_downscale_rows(rows, x0, width, factor)
