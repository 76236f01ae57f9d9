"""The exact-coverage rasteriser: smooth curves through points, and polygons filled by their area.

:func:`coverage` gives, for every pixel of a box, the fraction of its area
inside a union of polygons (exact along x, 16 sub-rows along y), so an edge
drawn through a landmark puts that landmark on the 50 % level.
:func:`spline`, :func:`ribbon` and :func:`ellipse` make the polygons; a
:class:`Canvas` blends colours through such masks in small regions of a
float32 BGR image.

Examples
--------
>>> from aam.synthetic.raster import coverage
>>> square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])   # pixel corners at +-0.5
>>> coverage([square], (0, 0, 3, 3)).round(2)
array([[0.25, 0.5 , 0.25],
       [0.5 , 1.  , 0.5 ],
       [0.25, 0.5 , 0.25]], dtype=float32)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import ArrayLike

__all__ = ["spline", "normals", "ribbon", "ellipse", "coverage", "Canvas"]

_SUBROWS = 16               # vertical samples per pixel of the rasteriser


def spline(points: ArrayLike, *, n: int = 8, closed: bool = False) -> np.ndarray:
    """Centripetal Catmull-Rom curve through `points` (passing exactly through them).

    `n` samples per segment, the first on its starting point; a `closed`
    curve also joins the last point to the first.
    """
    p = np.asarray(points, dtype=np.float64)
    if closed:
        ext = np.concatenate([p[-1:], p, p[:2]])
    else:
        ext = np.concatenate([2 * p[:1] - p[1:2], p, 2 * p[-1:] - p[-2:-1]])
    p0, p1, p2, p3 = ext[:-3], ext[1:-2], ext[2:-1], ext[3:]

    def knot(a, b):
        return np.maximum(np.sqrt(np.sqrt(((b - a) ** 2).sum(axis=1))), 1e-6)[:, None, None]

    t0 = np.zeros_like(knot(p0, p1))
    t1 = t0 + knot(p0, p1)
    t2 = t1 + knot(p1, p2)
    t3 = t2 + knot(p2, p3)
    t = t1 + (t2 - t1) * (np.arange(n) / n)[None, :, None]
    P0, P1, P2, P3 = (q[:, None, :] for q in (p0, p1, p2, p3))
    a1 = ((t1 - t) * P0 + (t - t0) * P1) / (t1 - t0)
    a2 = ((t2 - t) * P1 + (t - t1) * P2) / (t2 - t1)
    a3 = ((t3 - t) * P2 + (t - t2) * P3) / (t3 - t2)
    b1 = ((t2 - t) * a1 + (t - t0) * a2) / (t2 - t0)
    b2 = ((t3 - t) * a2 + (t - t1) * a3) / (t3 - t1)
    c = ((t2 - t) * b1 + (t - t1) * b2) / (t2 - t1)
    c[:, 0, :] = p1
    c = c.reshape(-1, 2)
    return c if closed else np.concatenate([c, p[-1:]])


def normals(curve: np.ndarray) -> np.ndarray:
    """Unit normals ``(-ty, tx)`` of a polyline (pointing inwards on a clockwise-on-screen loop)."""
    t = np.gradient(curve, axis=0)
    t /= np.maximum(np.sqrt((t ** 2).sum(axis=1)), 1e-12)[:, None]
    return np.stack([-t[:, 1], t[:, 0]], axis=1)


def ribbon(curve: np.ndarray, inside: ArrayLike, outside: ArrayLike) -> np.ndarray:
    """Polygon between ``curve + inside * n`` and ``curve - outside * n`` (per-point widths)."""
    n = normals(curve)
    a = curve + np.asarray(inside, dtype=np.float64).reshape(-1, 1) * n
    b = curve - np.asarray(outside, dtype=np.float64).reshape(-1, 1) * n
    return np.concatenate([a, b[::-1]])


def ellipse(centre: np.ndarray, ax: float, ay: float, u: np.ndarray, *, n: int = 40) -> np.ndarray:
    """Polygon of an ellipse with semi-axes `ax` along unit vector `u` and `ay` across."""
    t = 2.0 * np.pi * np.arange(n) / n
    v = np.array([-u[1], u[0]])
    return centre + np.cos(t)[:, None] * ax * u + np.sin(t)[:, None] * ay * v


def _box(polys, width, height, pad=1.0):
    allp = np.concatenate(polys)
    x0 = max(int(math.floor(allp[:, 0].min() - pad)), 0)
    y0 = max(int(math.floor(allp[:, 1].min() - pad)), 0)
    x1 = min(int(math.ceil(allp[:, 0].max() + pad)) + 1, width)
    y1 = min(int(math.ceil(allp[:, 1].max() + pad)) + 1, height)
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1 - x0, y1 - y0


def coverage(polys: Sequence[ArrayLike], box: tuple[int, int, int, int], *, sy: int = _SUBROWS) -> np.ndarray:
    """Area coverage in [0, 1] of the union of closed polygons over the pixels of `box`.

    Exact along x (each span's end is integrated over its pixel) and sampled
    at `sy` rows per pixel along y.  Pixel ``i`` covers ``[i - 0.5, i + 0.5]``.

    Each crossing of an edge with a sub-row adds ``dir * G(x)`` to that row,
    where ``G(x)_i = clamp(x - i + 0.5, 0, 1)`` is the part of pixel ``i``
    left of ``x`` and ``dir`` is +-1 by the edge's direction: the integral of
    the winding number over the pixel.  ``G`` is a step plus one fraction,
    so it is written as three entries of a difference array and summed up by
    one cumulative sum.
    """
    x0, y0, w, h = box
    rows = h * sy
    starts, ends = [], []
    for poly in polys:
        p = np.asarray(poly, dtype=np.float64)
        q = np.concatenate([p[1:], p[:1]])
        if np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]) < 0:     # one orientation for all
            p, q = q[::-1], p[::-1]
        starts.append(p)
        ends.append(q)
    p, q = np.concatenate(starts), np.concatenate(ends)
    ka = (p[:, 1] - (y0 - 0.5)) * sy - 0.5            # sub-row coordinate of each vertex
    kb = (q[:, 1] - (y0 - 0.5)) * sy - 0.5
    k0 = np.minimum(np.maximum(np.ceil(np.minimum(ka, kb)), 0), rows).astype(np.int64)
    k1 = np.minimum(np.maximum(np.ceil(np.maximum(ka, kb)), 0), rows).astype(np.int64)
    cnt = k1 - k0
    keep = np.flatnonzero(cnt > 0)
    if keep.size == 0:
        return np.zeros((h, w), dtype=np.float32)
    cnt = cnt[keep]
    e = np.repeat(keep, cnt)
    k = np.arange(e.size) + np.repeat(k0[keep] - (np.cumsum(cnt) - cnt), cnt)
    f = (k - ka[e]) / (kb[e] - ka[e])
    x = p[e, 0] + f * (q[e, 0] - p[e, 0]) - (x0 - 0.5)
    d = np.where(kb[e] > ka[e], 1.0 / sy, -1.0 / sy)
    stride = w + 2
    col = np.floor(x)
    frac = x - col
    col = np.minimum(np.maximum(col, -1), w).astype(np.int64)
    base = (k // sy) * stride                         # sub-rows of a pixel row add up
    ok = col >= 0
    mid = ok & (col < w)
    idx = np.concatenate([base[ok], base[mid] + col[mid], base[mid] + col[mid] + 1])
    wts = np.concatenate([d[ok], d[mid] * (frac[mid] - 1.0), -d[mid] * frac[mid]])
    acc = np.bincount(idx, wts, minlength=h * stride)
    cov = np.abs(np.cumsum(acc.reshape(h, stride), axis=1)[:, :w])
    return np.minimum(cov, 1.0).astype(np.float32)


class Canvas:
    """A float32 BGR image with painting helpers working in small regions."""

    def __init__(self, image: np.ndarray):
        self.img = image
        self.h, self.w = image.shape[:2]

    def mask(self, polys: Sequence[ArrayLike], *, pad: float = 1.0, soft: float = 0.0,
             exact: bool = True) -> tuple[tuple[int, int, int, int] | None, np.ndarray | None]:
        """Coverage of `polys` in their bounding box, optionally blurred by `soft` pixels.

        ``exact=False`` uses OpenCV's anti-aliased fill (edges within about
        a quarter pixel): for shading that is blurred anyway and for layers
        whose edges are not landmarks.  Returns ``(None, None)`` when the
        polygons lie outside the image.
        """
        polys = [np.asarray(p, dtype=np.float64) for p in polys]
        box = _box(polys, self.w, self.h, pad + 3.0 * soft)
        if box is None:
            return None, None
        if exact:
            m = coverage(polys, box)
        else:
            x0, y0, w, h = box
            m8 = np.zeros((h, w), dtype=np.uint8)
            fixed = [np.round((p - (x0, y0)) * 16.0).astype(np.int32) for p in polys]
            cv2.fillPoly(m8, fixed, 255, cv2.LINE_AA, 4)
            m = m8.astype(np.float32) * np.float32(1.0 / 255.0)
        if soft > 0:
            m = cv2.GaussianBlur(m, (0, 0), soft)
        return box, m

    def blend(self, box: tuple[int, int, int, int], m: np.ndarray, color: ArrayLike, *,
              alpha: float = 1.0) -> None:
        """Move the pixels of `box` towards `color` by ``alpha * m`` (in place)."""
        x0, y0, w, h = box
        roi = self.img[y0:y0 + h, x0:x0 + w]
        a = (m * alpha)[:, :, None]
        roi += a * (np.asarray(color, dtype=np.float32) - roi)

    def paint(self, polys: Sequence[ArrayLike], color: ArrayLike, *, alpha: float = 1.0, soft: float = 0.0,
              exact: bool = True) -> tuple[tuple[int, int, int, int] | None, np.ndarray | None]:
        """Blend `color` through the mask of `polys` (:meth:`mask`); returns that box and mask."""
        box, m = self.mask(polys, soft=soft, exact=exact)
        if box is not None:
            self.blend(box, m, color, alpha=alpha)
        return box, m
