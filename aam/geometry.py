"""Similarity transforms of the plane: fit, apply, invert, compose, scale.

A similarity is held as four numbers ``(a, b, tx, ty)``, the one
representation used throughout the library (Procrustes, the shape model's
pose, the AAM and ASM fits, the tracker)::

    x' = a x - b y + tx
    y' = b x + a y + ty

so ``a = s cos(theta)``, ``b = s sin(theta)``: a rotation by ``theta``, a
scale ``s`` and a translation, never a reflection. The least-squares fit of
one point set onto another is linear in these numbers, and composing two is
multiplying ``a + ib`` as complex numbers.

The functions here take and give numpy arrays; :func:`fitted_scale` and
:func:`fit_weighted_similarity` are compiled, for the inner loops of the
fits (they can be called from other compiled code too).

Examples
--------
>>> src = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
>>> pose = np.array([0.0, 2.0, 5.0, 5.0])             # turn 90 degrees, scale 2, shift (5, 5)
>>> dst = apply_similarity(src, pose)
>>> dst.tolist()
[[5.0, 5.0], [5.0, 7.0], [3.0, 5.0]]
>>> np.allclose(fit_similarity(src, dst), pose)
True
>>> np.allclose(apply_similarity(dst, invert_similarity(pose)), src)
True
>>> float(similarity_scale(pose))
2.0
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .errors import ParameterError, ParameterTypeError, ShapeError
from .jit import kernel

__all__ = [
    "IDENTITY",
    "as_similarity",
    "similarity_matrix",
    "apply_similarity",
    "invert_similarity",
    "compose_similarity",
    "similarity_scale",
    "fit_similarity",
    "fitted_scale",
    "fit_weighted_similarity",
]

#: The identity similarity ``(1, 0, 0, 0)``.
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def as_similarity(params: ArrayLike, name: str = "pose") -> np.ndarray:
    """`params` as a finite float64 similarity ``(a, b, tx, ty)``, or an error naming `name`.

    Raises
    ------
    ParameterTypeError
        For anything but numbers.
    ParameterError
        For another count of values, or a NaN or an infinity.
    """
    try:
        p = np.asarray(params, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterTypeError(f"{name}: expected a similarity (a, b, tx, ty), got {params!r}") from None
    if p.shape != (4,) or not np.all(np.isfinite(p)):
        raise ParameterError(f"{name}: expected four finite numbers (a, b, tx, ty), got {params!r}")
    return p


def similarity_matrix(params: ArrayLike) -> np.ndarray:
    """The 2x3 matrix of ``(a, b, tx, ty)``, as ``cv2.warpAffine`` takes it."""
    a, b, tx, ty = as_similarity(params, "params")
    return np.array([[a, -b, tx], [b, a, ty]])


def _unpack(params):
    """``(a, b, tx, ty)`` of `params`, or `ParameterError` (an inner step: no other check)."""
    try:
        a, b, tx, ty = params
    except (TypeError, ValueError):
        raise ParameterError(f"params: expected a similarity (a, b, tx, ty), got {params!r}") from None
    return a, b, tx, ty


def apply_similarity(points: np.ndarray, params: ArrayLike) -> np.ndarray:
    """Map ``(..., 2)`` points through the similarity ``(a, b, tx, ty)``."""
    a, b, tx, ty = _unpack(params)
    x, y = points[..., 0], points[..., 1]
    return np.stack([a * x - b * y + tx, b * x + a * y + ty], axis=-1)


def invert_similarity(params: ArrayLike) -> np.ndarray:
    """The inverse of the similarity ``(a, b, tx, ty)``.

    Raises
    ------
    ShapeError
        For a similarity of zero scale.
    """
    a, b, tx, ty = _unpack(params)
    d = a * a + b * b
    if not 0 < d < np.inf:
        raise ShapeError(f"similarity {list(params)!r}: of zero or non-finite scale, it cannot be inverted")
    ia, ib = a / d, -b / d
    return np.array([ia, ib, -(ia * tx - ib * ty), -(ib * tx + ia * ty)])


def compose_similarity(first: ArrayLike, then: ArrayLike) -> np.ndarray:
    """The similarity that applies `first`, then `then`."""
    a1, b1, tx1, ty1 = _unpack(first)
    a2, b2, tx2, ty2 = _unpack(then)
    return np.array([
        a2 * a1 - b2 * b1,
        b2 * a1 + a2 * b1,
        a2 * tx1 - b2 * ty1 + tx2,
        b2 * tx1 + a2 * ty1 + ty2,
    ])


def similarity_scale(params: ArrayLike) -> float:
    """The scale ``s = |a + ib|`` of the similarity ``(a, b, tx, ty)``."""
    return float(np.hypot(params[0], params[1]))


def fit_similarity(source: np.ndarray, target: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Least-squares similarity ``(a, b, tx, ty)`` taking `source` onto `target`.

    The inner step of Procrustes analysis and of every pose fit, so it does
    not check its arguments: both are ``(N, 2)`` float arrays of the same
    length (see :func:`aam.procrustes.align` for the checked version).

    Parameters
    ----------
    source, target : (N, 2) ndarray
    weights : (N,) ndarray, optional
        Non-negative weight of each point, not all zero.

    Raises
    ------
    ShapeError
        When `source` is degenerate (all its points coincide).
    """
    if weights is None:
        ms, mt = source.mean(axis=0), target.mean(axis=0)
        s, t = source - ms, target - mt
        w = 1.0
    else:
        w = weights[:, None] / weights.sum()
        ms, mt = (w * source).sum(axis=0), (w * target).sum(axis=0)
        s, t = source - ms, target - mt
    norm = np.sum(w * s * s)
    if norm <= 1e-300:
        raise ShapeError("cannot align a degenerate shape (all points coincide)")
    a = np.sum(w * (s * t)) / norm
    b = np.sum(w * (s[:, 0:1] * t[:, 1:2] - s[:, 1:2] * t[:, 0:1])) / norm
    tx = mt[0] - (a * ms[0] - b * ms[1])
    ty = mt[1] - (b * ms[0] + a * ms[1])
    return np.array([a, b, tx, ty])


@kernel
def fitted_scale(source, target):
    """The scale of the least-squares similarity taking `source` onto `target` ((N, 2) each), compiled.

    A degenerate `source` gives 0 (where :func:`fit_similarity` raises).
    """
    n = source.shape[0]
    mx = my = tx = ty = 0.0
    for i in range(n):
        mx += source[i, 0]
        my += source[i, 1]
        tx += target[i, 0]
        ty += target[i, 1]
    mx, my, tx, ty = mx / n, my / n, tx / n, ty / n
    a = b = norm = 0.0
    for i in range(n):
        u, v, x, y = source[i, 0] - mx, source[i, 1] - my, target[i, 0] - tx, target[i, 1] - ty
        a += u * x + v * y
        b += u * y - v * x
        norm += u * u + v * v
    return np.hypot(a, b) / max(norm, 1e-300)


@kernel(fast=False)
def fit_weighted_similarity(source, target, weights):
    """Weighted least-squares ``(a, b, tx, ty)`` taking `source` onto `target` ((N, 2) each), compiled.

    `weights` (N,) need not sum to 1. A degenerate `source` (all the weight
    on one point) gives ``a = b = nan`` and the translation between the
    weighted centroids.
    """
    total = weights.sum()
    sx = sy = dx = dy = 0.0
    for i in range(source.shape[0]):
        sx += weights[i] * source[i, 0]
        sy += weights[i] * source[i, 1]
        dx += weights[i] * target[i, 0]
        dy += weights[i] * target[i, 1]
    sx, sy, dx, dy = sx / total, sy / total, dx / total, dy / total
    num_a = num_b = den = 0.0
    for i in range(source.shape[0]):
        u, v = source[i, 0] - sx, source[i, 1] - sy
        x, y = target[i, 0] - dx, target[i, 1] - dy
        num_a += weights[i] * (u * x + v * y)
        num_b += weights[i] * (u * y - v * x)
        den += weights[i] * (u * u + v * v)
    if not den > 1e-300 * total:
        return np.nan, np.nan, dx, dy
    a, b = num_a / den, num_b / den
    return a, b, dx - (a * sx - b * sy), dy - (b * sx + a * sy)
