"""Area-averaging reductions of gray images, as ``cv2.INTER_AREA`` computes them (compiled).

A fit samples its model's frame from a view of the image brought to the
frame's resolution; reducing without averaging would alias. The integer
part of a reduction is an exact block average (:func:`block_average`), the
rest (less than 2x) an area resize of the smaller image
(:func:`area_resize`); both give OpenCV's values, 2-3x faster.
"""

from __future__ import annotations

import numpy as np
from numba import uint64

from ..jit import kernel

__all__ = ["block_average", "area_resize", "downscale_rows"]


@kernel
def block_average(rows, x0, k, scale, out):
    """Means of `k` x `k` pixel blocks, times `scale`: ``cv2.INTER_AREA`` at 1/k, from any dtype.

    Block ``(i, j)`` covers ``rows[i k : (i + 1) k, x0 + j k : x0 + (j + 1) k]``.
    `rows` is passed whole-width (a C-contiguous slice of rows) and the
    columns are offset by `x0`, which keeps the reads contiguous and
    vectorised (a column slice would not be). Each block row is summed down
    the columns first, then across, unrolled for k = 2, 3, 4 (2-5x faster
    than a loop over k). NaN and inf propagate.

    Parameters
    ----------
    rows : (H, W) array, C-contiguous, any real dtype; H >= k * out rows
    x0, k : int
    scale : float
    out : (h, w) float32, output; ``x0 + k w <= W``
    """
    height, width = out.shape
    kk = uint64(k)
    n = uint64(width) * kk
    column = np.empty(n, np.float32)          # one block row summed down the columns
    norm = np.float32(scale / (k * k))
    start = uint64(x0)
    one, two, three = uint64(1), uint64(2), uint64(3)
    for i in range(height):
        first = rows[uint64(i) * kk]
        for x in range(n):
            column[x] = np.float32(first[start + x])
        for dy in range(1, k):
            row = rows[uint64(i) * kk + uint64(dy)]
            for x in range(n):
                column[x] += np.float32(row[start + x])
        o = out[i]
        if k == 2:
            for j in range(width):
                b = uint64(j) * kk
                o[j] = (column[b] + column[b + one]) * norm
        elif k == 3:
            for j in range(width):
                b = uint64(j) * kk
                o[j] = (column[b] + column[b + one] + column[b + two]) * norm
        elif k == 4:
            for j in range(width):
                b = uint64(j) * kk
                o[j] = (column[b] + column[b + one] + column[b + two] + column[b + three]) * norm
        else:
            for j in range(width):
                total = np.float32(0.0)
                for dx in range(k):
                    total += column[uint64(j) * kk + uint64(dx)]
                o[j] = total * norm


@kernel
def _area_taps(n_src, n_out):
    """Per output pixel, the source pixels its box ``[j s, (j + 1) s)`` (``s = n_src / n_out``)
    overlaps and the overlaps' lengths over ``s``; padded with consecutive indices of weight 0,
    clipped to the last pixel."""
    scale = n_src / n_out
    taps = int(np.ceil(scale)) + 1
    index = np.zeros((n_out, taps), np.uint64)
    weight = np.zeros((n_out, taps), np.float32)
    for j in range(n_out):
        lo, hi = j * scale, min((j + 1) * scale, float(n_src))
        i = int(np.floor(lo))
        for t in range(taps):
            index[j, t] = uint64(min(i + t, n_src - 1))
            if i + t < hi:
                weight[j, t] = (min(hi, i + t + 1.0) - max(lo, float(i + t))) / scale
    return index, weight


@kernel
def area_resize(src, out):
    """``cv2.resize(src, out.shape[::-1], interpolation=cv2.INTER_AREA)`` for a reduction (out no larger).

    Each output pixel is the mean of `src` over its box, by exact overlaps
    (the same values as OpenCV's to float rounding); rows are combined
    first (vectorised), then columns, with three taps unrolled for
    reductions of less than 2x (3x faster than OpenCV's general path).

    Parameters
    ----------
    src : (H, W) float32, C-contiguous
    out : (h, w) float32, output; h <= H, w <= W
    """
    height, width = src.shape
    h, w = out.shape
    xi, xw = _area_taps(width, w)
    yi, yw = _area_taps(height, h)
    taps = xi.shape[1]
    line = np.zeros(width + taps, np.float32)          # one output row's mix of source rows, zero-padded
    for i in range(h):
        line[:width] = 0.0
        for t in range(yi.shape[1]):
            wt = yw[i, t]
            row = src[yi[i, t]]
            for x in range(width):
                line[x] += wt * row[x]
        o = out[i]
        if taps == 3:
            for j in range(w):
                x = xi[j, 0]
                o[j] = xw[j, 0] * line[x] + xw[j, 1] * line[x + uint64(1)] + xw[j, 2] * line[x + uint64(2)]
        else:
            for j in range(w):
                total = np.float32(0.0)
                for t in range(taps):
                    total += xw[j, t] * line[xi[j, 0] + uint64(t)]
                o[j] = total


@kernel
def downscale_rows(rows, x0, width, factor):
    """:func:`aam.features.downscale` of ``rows[:, x0:x0 + width]`` by `factor` (< 1).

    `rows` is C-contiguous float32 (a slice of whole rows). Returns the
    reduced image (a new C-contiguous float32 array) and the per-axis
    factors ``(fx, fy)`` applied.
    """
    h, w = rows.shape[0], width
    k = int(np.floor(1.0 / factor + 1e-9))
    if k >= 2 and h >= 2 * k and w >= 2 * k:
        h, w = h // k * k, w // k * k
        image = np.empty((h // k, w // k), np.float32)
        block_average(rows, x0, k, 1.0, image)
    else:
        image = np.ascontiguousarray(rows[:, x0:x0 + w])
    nw, nh = max(2, int(np.round(w * factor))), max(2, int(np.round(h * factor)))
    if nw != image.shape[1] or nh != image.shape[0]:
        small = np.empty((nh, nw), np.float32)
        area_resize(image, small)
        image = small
    return image, nw / w, nh / h
