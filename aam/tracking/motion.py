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
from ..geometry import apply_similarity, fit_similarity

__all__ = ["predict_shape", "residual_motion"]


def _motion(prev, cur):
    """``(a, b)`` of the least-squares similarity from `prev` to `cur` about their centroids;
    ``(1, 0)`` when `prev` is degenerate."""
    try:
        a, b, _, _ = fit_similarity(prev, cur)
    except ShapeError:
        return 1.0, 0.0
    return a, b


def predict_shape(prev: np.ndarray, prev2: np.ndarray, damping: float = 1.0) -> np.ndarray:
    """Constant-velocity prediction of the next shape from the last two.

    The similarity (translation, rotation, scale) taking `prev2` to `prev`
    is applied once more to `prev`, scaled by `damping` (0: no motion
    model, 1: full constant velocity). The shape itself is not extrapolated.
    """
    a, b = _motion(prev2, prev)
    if damping != 1.0:
        scale, angle = np.hypot(a, b) ** damping, damping * np.arctan2(b, a)
        a, b = scale * np.cos(angle), scale * np.sin(angle)
    c1, c2 = prev.mean(axis=0), prev2.mean(axis=0)
    step = damping * (c1 - c2)
    return apply_similarity(prev - c1, (a, b, 0.0, 0.0)) + c1 + step


def residual_motion(prev: np.ndarray, cur: np.ndarray) -> float:
    """Mean landmark motion from `prev` to `cur` left after the best similarity (pixels)."""
    try:
        moved = apply_similarity(prev, fit_similarity(prev, cur))
    except ShapeError:
        moved = prev - prev.mean(axis=0) + cur.mean(axis=0)
    return float(np.mean(np.linalg.norm(cur - moved, axis=1)))
