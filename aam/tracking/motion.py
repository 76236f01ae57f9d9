"""A face's motion between frames: the prediction a track starts each frame from, and what is left of it.

Examples
--------
>>> square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
>>> predict_shape(square + [2.0, 0.0], square).round(6).tolist()     # moving 2 px right a frame
[[4.0, 0.0], [14.0, 0.0], [14.0, 10.0], [4.0, 10.0]]
>>> residual_motion(square, square * 1.5 + 7)                       # a similarity: nothing left
0.0
"""

from __future__ import annotations

import numpy as np

from ..errors import ShapeError
from ..geometry import apply_similarity, fit_similarity, fit_weighted_similarity
from ..jit import kernel

__all__ = ["predict_shape", "residual_motion", "extrapolate"]


def predict_shape(prev: np.ndarray, prev2: np.ndarray, damping: float = 1.0) -> np.ndarray:
    """Constant-velocity prediction of the next shape from the last two.

    The similarity (translation, rotation, scale) taking `prev2` to `prev`
    is applied once more to `prev`, scaled by `damping` (0: no motion
    model, 1: full constant velocity). The shape itself is not extrapolated.
    (:func:`extrapolate`, compiled: it runs every frame.)
    """
    prev = np.ascontiguousarray(prev, dtype=np.float64)
    out = np.empty_like(prev)
    extrapolate(prev, np.ascontiguousarray(prev2, dtype=np.float64), float(damping), out)
    return out


def residual_motion(prev: np.ndarray, cur: np.ndarray) -> float:
    """Mean landmark motion from `prev` to `cur` left after the best similarity (pixels)."""
    try:
        moved = apply_similarity(prev, fit_similarity(prev, cur))
    except ShapeError:
        moved = prev - prev.mean(axis=0) + cur.mean(axis=0)
    return float(np.mean(np.linalg.norm(cur - moved, axis=1)))


@kernel
def extrapolate(prev, prev2, damping, out):
    """`prev` moved once more by the similarity from `prev2` to `prev`, raised to the power `damping`,
    about its centroid, into `out` (a degenerate `prev2` moves by the translation alone)."""
    n = prev.shape[0]
    a, b, _, _ = fit_weighted_similarity(prev2, prev, np.ones(n))
    if not (np.isfinite(a) and np.isfinite(b)):
        a, b = 1.0, 0.0
    if damping != 1.0:
        scale, angle = np.hypot(a, b) ** damping, damping * np.arctan2(b, a)
        a, b = scale * np.cos(angle), scale * np.sin(angle)
    c1x = c1y = c2x = c2y = 0.0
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
