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
:func:`fit_weighted_similarity` are compiled (:mod:`aam.geometry_loops`), for
the inner loops of the fits, which call them without Python.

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
>>> round(fitted_scale(src, dst), 12)
2.0
>>> np.allclose(fit_weighted_similarity(src, dst, np.array([1.0, 2.0, 3.0])), pose)
True
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .errors import ParameterError, ParameterTypeError, ShapeError
from .geometry_loops import fit_weighted_similarity, fitted_scale

__all__ = [
    "IDENTITY",
    "as_similarity",
    "similarity_matrix",
    "apply_similarity",
    "apply_similarities",
    "fit_similarities",
    "invert_similarity",
    "invert_similarities",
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


def apply_similarities(points: np.ndarray, params: np.ndarray) -> np.ndarray:
    """Map each of ``(K, N, 2)`` point sets through its own similarity of ``(K, 4)`` `params`
    (the arithmetic of :func:`apply_similarity`, so each set comes out bit for bit the same).

    >>> apply_similarities(np.ones((2, 1, 2)), np.array([[1.0, 0, 0, 0], [2.0, 0, 1, 0]])).tolist()
    [[[1.0, 1.0]], [[3.0, 2.0]]]
    """
    a, b, tx, ty = (v[:, None] for v in np.asarray(params, dtype=np.float64).T)
    x, y = points[..., 0], points[..., 1]
    return np.stack([a * x - b * y + tx, b * x + a * y + ty], axis=-1)


def invert_similarities(params: np.ndarray) -> np.ndarray:
    """The inverse of each similarity of ``(K, 4)`` `params` (as :func:`invert_similarity`, bit for bit).

    Raises
    ------
    ShapeError
        For a similarity of zero scale.
    """
    a, b, tx, ty = np.asarray(params, dtype=np.float64).T
    d = a * a + b * b
    if not np.all((0 < d) & (d < np.inf)):
        k = int(np.argmin((0 < d) & (d < np.inf)))
        raise ShapeError(f"similarity {list(params[k])!r}: of zero or non-finite scale, it cannot be inverted")
    ia, ib = a / d, -b / d
    return np.stack([ia, ib, -(ia * tx - ib * ty), -(ib * tx + ia * ty)], axis=1)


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


def fit_similarities(sources: np.ndarray, target: np.ndarray) -> np.ndarray:
    """The least-squares similarity ``(a, b, tx, ty)`` taking each of ``(K, N, 2)`` `sources` onto the
    ``(N, 2)`` `target`, ``(K, 4)``: :func:`fit_similarity` of each, in one pass (unchecked as it is).

    >>> square = np.array([[0.0, 0], [1, 0], [1, 1], [0, 1]])
    >>> fit_similarities(np.stack([square, 2 * square + 1]), square).round(12).tolist()
    [[1.0, 0.0, 0.0, 0.0], [0.5, 0.0, -0.5, -0.5]]

    Raises
    ------
    ShapeError
        When a source is degenerate (all its points coincide).
    """
    ms, mt = sources.mean(axis=1), target.mean(axis=0)
    s, t = sources - ms[:, None], target - mt
    norm = np.sum(s * s, axis=(1, 2))
    if not np.all(norm > 1e-300):
        raise ShapeError(f"sources[{int(np.argmin(norm > 1e-300))}]: cannot align a degenerate shape "
                         f"(all points coincide)")
    a = np.sum(s * t, axis=(1, 2)) / norm
    b = np.sum(s[..., 0] * t[:, 1] - s[..., 1] * t[:, 0], axis=1) / norm
    tx = mt[0] - (a * ms[:, 0] - b * ms[:, 1])
    ty = mt[1] - (b * ms[:, 0] + a * ms[:, 1])
    return np.stack([a, b, tx, ty], axis=1)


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
