"""Where a reference frame's pixels land on a shape, and what they read there (compiled).

Pixel ``p`` of the frame lies in the triangle with corners ``vertices[p]``
at the barycentric ``weights[p]``; warped onto a shape it lands at the same
barycentric combination of that shape's corners. :func:`warp_maps` gives
those positions as ``cv2.remap`` maps (for :meth:`PiecewiseAffineWarp.sample
<aam.warp.PiecewiseAffineWarp.sample>`); :func:`sample_texture` computes them
and samples a feature image there in one pass, for the fitting loops.
"""

from __future__ import annotations

import numpy as np
from numba import int32, uint64

from ..jit import kernel

__all__ = ["warp_maps", "sample_texture"]


@kernel
def warp_maps(vertices, weights, shapes, out):
    """Image positions of the frame's pixels for each of K shapes, as remap maps.

    Parameters
    ----------
    vertices : (P, 3) int64
    weights : (P, 3) float64
    shapes : (K, N, 2) float64
    out : (M, 2) float32, M >= K P, output
        Rows ``k P .. (k+1) P - 1`` get shape ``k``'s positions; the rest is
        set to -10 (outside any image: samples there are the border value).
    """
    n_pix = vertices.shape[0]
    for k in range(shapes.shape[0]):
        base = k * n_pix
        for p in range(n_pix):
            a, b, c = vertices[p, 0], vertices[p, 1], vertices[p, 2]
            wa, wb, wc = weights[p, 0], weights[p, 1], weights[p, 2]
            out[base + p, 0] = wa * shapes[k, a, 0] + wb * shapes[k, b, 0] + wc * shapes[k, c, 0]
            out[base + p, 1] = wa * shapes[k, a, 1] + wb * shapes[k, b, 1] + wc * shapes[k, c, 1]
    out[shapes.shape[0] * n_pix:] = -10.0


@kernel
def sample_texture(view, vertices, weights, shape, out):
    """The texture of one shape, bilinear with border 0: :func:`warp_maps` and ``cv2.remap`` in one pass.

    Interpolation is exact at the warped positions (OpenCV's remap rounds
    them to 1/32 pixel for some channel counts, so the two differ by up to
    that). Indices are unsigned where they cannot be negative, which spares
    numba's wrap-around test on every read (2x faster), and the loop over
    pixels is compiled apart for one and two channels (1.5x faster than a
    loop over channels inside it).

    Parameters
    ----------
    view : (H, W, C) float32, C-contiguous
    vertices, weights : (P, 3) int64, float64
    shape : (N, 2) float64
    out : (P C,) float32, output
    """
    n_pix = vertices.shape[0]
    xs, ys = np.empty(n_pix), np.empty(n_pix)
    for p in range(n_pix):
        a, b, c = vertices[p, 0], vertices[p, 1], vertices[p, 2]
        wa, wb, wc = weights[p, 0], weights[p, 1], weights[p, 2]
        xs[p] = wa * shape[a, 0] + wb * shape[b, 0] + wc * shape[c, 0]
        ys[p] = wa * shape[a, 1] + wb * shape[b, 1] + wc * shape[c, 1]
    n_ch = view.shape[2]
    if n_ch == 2:
        _bilinear(view, xs, ys, out, 2)
    elif n_ch == 1:
        _bilinear(view, xs, ys, out, 1)
    else:
        _bilinear(view, xs, ys, out, n_ch)


@kernel(inline="always")
def _bilinear(view, xs, ys, out, n_ch):
    """Bilinear samples of `view` ((H, W, `n_ch`)) at ``(xs, ys)`` into `out`, 0 outside."""
    height, width = view.shape[0], view.shape[1]
    flat = view.reshape(-1)
    step = uint64(n_ch)
    row = uint64(width) * step
    one = np.float32(1.0)
    for p in range(xs.shape[0]):
        x, y = xs[p], ys[p]
        o = uint64(p) * step
        if 0.0 <= x < width - 1 and 0.0 <= y < height - 1:          # the 2 x 2 neighbours inside
            sx, sy = int32(x), int32(y)
            fx, fy = np.float32(x - sx), np.float32(y - sy)
            w00, w01 = (one - fy) * (one - fx), (one - fy) * fx
            w10, w11 = fy * (one - fx), fy * fx
            i = uint64(sy) * row + uint64(sx) * step
            j = i + row
            for ch in range(n_ch):
                u = uint64(ch)
                out[o + u] = w00 * flat[i + u] + w01 * flat[i + step + u] + w10 * flat[j + u] + w11 * flat[j + step + u]
        elif -1.0 < x < width and -1.0 < y < height:                # on the edge: outside counts as 0
            fx0, fy0 = np.floor(x), np.floor(y)
            sx0, sy0 = int(fx0), int(fy0)
            fx, fy = np.float32(x - fx0), np.float32(y - fy0)
            for ch in range(n_ch):
                v = np.float32(0.0)
                for dy in range(2):
                    for dx in range(2):
                        xx, yy = sx0 + dx, sy0 + dy
                        if 0 <= xx < width and 0 <= yy < height:
                            v += view[yy, xx, ch] * (fx if dx else one - fx) * (fy if dy else one - fy)
                out[o + uint64(ch)] = v
        else:                                                       # outside, or NaN
            for ch in range(n_ch):
                out[o + uint64(ch)] = 0.0
