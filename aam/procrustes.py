"""Similarity alignment and generalized Procrustes analysis.

A similarity transform is held as four numbers ``(a, b, tx, ty)``::

    x' = a x - b y + tx
    y' = b x + a y + ty

so ``a = s cos(theta)``, ``b = s sin(theta)``. It has no reflection, and the
least-squares fit of one point set to another is linear in these numbers.
"""

from dataclasses import dataclass

import numpy as np

from .errors import ShapeError
from .validation import as_points

__all__ = [
    "similarity_matrix",
    "apply_similarity",
    "invert_similarity",
    "compose_similarity",
    "align",
    "generalized_procrustes",
    "GPAResult",
]

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def similarity_matrix(params):
    """Return the 2x3 matrix (as ``cv2.warpAffine`` takes it) of ``(a, b, tx, ty)``."""
    a, b, tx, ty = np.asarray(params, dtype=np.float64)
    return np.array([[a, -b, tx], [b, a, ty]])


def apply_similarity(points, params):
    """Map ``(N, 2)`` points through the similarity ``(a, b, tx, ty)``."""
    a, b, tx, ty = params
    x, y = points[..., 0], points[..., 1]
    return np.stack([a * x - b * y + tx, b * x + a * y + ty], axis=-1)


def invert_similarity(params):
    """Return the inverse of the similarity ``(a, b, tx, ty)``."""
    a, b, tx, ty = params
    d = a * a + b * b
    if d <= 0:
        raise ShapeError("similarity with zero scale cannot be inverted")
    ia, ib = a / d, -b / d
    return np.array([ia, ib, -(ia * tx - ib * ty), -(ib * tx + ia * ty)])


def compose_similarity(first, then):
    """Return the similarity that applies `first`, then `then`."""
    a1, b1, tx1, ty1 = first
    a2, b2, tx2, ty2 = then
    return np.array([
        a2 * a1 - b2 * b1,
        b2 * a1 + a2 * b1,
        a2 * tx1 - b2 * ty1 + tx2,
        b2 * tx1 + a2 * ty1 + ty2,
    ])


def _fit_similarity(source, target, weights=None):
    """Least-squares ``(a, b, tx, ty)`` taking `source` onto `target` (no checks)."""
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


def align(source, target, weights=None):
    """Least-squares similarity (no reflection) taking `source` onto `target`.

    Parameters
    ----------
    source, target : (N, 2) array_like
        Corresponding points.
    weights : (N,) array_like, optional
        Non-negative weight of each point.

    Returns
    -------
    aligned : (N, 2) ndarray
        `source` mapped onto `target`.
    params : (4,) ndarray
        The similarity ``(a, b, tx, ty)``; see :func:`similarity_matrix`.

    Examples
    --------
    >>> src = np.array([[0., 0.], [1., 0.], [0., 1.]])
    >>> dst = 2 * src[:, ::-1] * [-1, 1] + 5       # rotate 90 deg, scale 2, shift
    >>> _, params = align(src, dst)
    >>> np.round(params, 6).tolist()
    [0.0, 2.0, 5.0, 5.0]
    """
    source = as_points(source, name="source")
    target = as_points(target, n_points=len(source), name="target")
    if weights is not None:
        weights = np.asarray(weights, dtype=np.float64)
        if weights.shape != (len(source),) or np.any(weights < 0) or not np.all(np.isfinite(weights)):
            raise ShapeError(f"weights: expected {len(source)} finite non-negative values")
        if weights.sum() <= 0:
            raise ShapeError("weights: all zero")
    params = _fit_similarity(source, target, weights)
    return apply_similarity(source, params), params


@dataclass
class GPAResult:
    """Outcome of :func:`generalized_procrustes`.

    Attributes
    ----------
    mean : (N, 2) ndarray
        The converged mean: centred at the origin, unit Frobenius norm.
    aligned : (K, N, 2) ndarray
        Every shape aligned onto the mean.
    transforms : (K, 4) ndarray
        The similarity ``(a, b, tx, ty)`` taking each input shape to `aligned`.
    n_iter : int
    converged : bool
    """

    mean: np.ndarray
    aligned: np.ndarray
    transforms: np.ndarray
    n_iter: int
    converged: bool


def _normalise(shape):
    centred = shape - shape.mean(axis=0)
    norm = np.linalg.norm(centred)
    if norm <= 1e-300:
        raise ShapeError("degenerate shape: all points coincide")
    return centred / norm


def generalized_procrustes(shapes, max_iter=100, tol=1e-10):
    """Align a set of shapes to their common mean (generalized Procrustes analysis).

    The mean is kept centred, of unit norm and in the orientation of the
    first shape, so the result does not drift.

    Parameters
    ----------
    shapes : sequence of (N, 2) array_like
    max_iter : int
    tol : float
        Stop when the mean moves less than this (Frobenius norm).

    Returns
    -------
    GPAResult
    """
    shapes = [as_points(s, name=f"shapes[{i}]") for i, s in enumerate(shapes)]
    if len(shapes) < 2:
        raise ShapeError(f"shapes: need at least 2 shapes for Procrustes analysis, got {len(shapes)}")
    n = len(shapes[0])
    for i, s in enumerate(shapes):
        if len(s) != n:
            raise ShapeError(f"shapes[{i}]: has {len(s)} points, shapes[0] has {n}")
    if n < 2:
        raise ShapeError("shapes: need at least 2 points per shape")
    stack = np.stack(shapes)
    for i, s in enumerate(stack):
        if np.ptp(s, axis=0).max() <= 1e-12 * max(1.0, np.abs(s).max()):
            raise ShapeError(f"shapes[{i}]: degenerate shape (all points coincide)")

    reference = _normalise(stack[0])
    mean = reference
    converged = False
    for it in range(1, max_iter + 1):
        transforms = np.array([_fit_similarity(s, mean) for s in stack])
        aligned = np.stack([apply_similarity(s, t) for s, t in zip(stack, transforms)])
        new_mean = _normalise(aligned.mean(axis=0))
        new_mean = apply_similarity(new_mean, _fit_similarity(new_mean, reference))
        new_mean = _normalise(new_mean)
        change = np.linalg.norm(new_mean - mean)
        mean = new_mean
        if change < tol:
            converged = True
            break
    transforms = np.array([_fit_similarity(s, mean) for s in stack])
    aligned = np.stack([apply_similarity(s, t) for s, t in zip(stack, transforms)])
    return GPAResult(mean=mean, aligned=aligned, transforms=transforms, n_iter=it, converged=converged)
