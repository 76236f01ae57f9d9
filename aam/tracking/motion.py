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
from .motion_loops import extrapolate

__all__ = ["predict_shape", "residual_motion", "extrapolate"]


def predict_shape(prev: np.ndarray, prev2: np.ndarray, damping: float = 1.0) -> np.ndarray:
    """Constant-velocity prediction of the next shape from the last two.

    The similarity (translation, rotation, scale) taking `prev2` to `prev`
    is applied once more to `prev`, scaled by `damping` (0: no motion
    model, 1: full constant velocity). The shape itself is not extrapolated.
    (:func:`extrapolate`, compiled in :mod:`aam.tracking.motion_loops`: it runs
    every frame.)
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
