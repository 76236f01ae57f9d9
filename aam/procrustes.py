"""Similarity alignment and generalized Procrustes analysis.

Procrustes analysis divides translation, rotation and scale out of a set of
shapes, so that what is left -- and what the shape model's PCA sees -- is
shape. Similarities are ``(a, b, tx, ty)`` as :mod:`aam.geometry` holds them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .errors import ShapeError
# apply / invert / compose are imported here too, where they were defined before aam.geometry
from .geometry import (apply_similarities, apply_similarity, compose_similarity, fit_similarities,  # noqa: F401
                       fit_similarity, invert_similarity)
from .limits import MAX_ITERATIONS
from .validation import as_count, as_number, as_points, as_vector

__all__ = ["align", "generalized_procrustes", "GPAResult"]


def align(source: ArrayLike, target: ArrayLike, weights: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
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
        The similarity ``(a, b, tx, ty)``; see :mod:`aam.geometry`.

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
        weights = as_vector(weights, "weights", length=len(source))
        if np.any(weights < 0):
            raise ShapeError(f"weights: expected {len(source)} finite non-negative values")
        if weights.sum() <= 0:
            raise ShapeError("weights: all zero")
    params = fit_similarity(source, target, weights)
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


def generalized_procrustes(shapes, *, max_iter: int = 100, tol: float = 1e-10) -> GPAResult:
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
    max_iter = as_count(max_iter, "max_iter", 1, MAX_ITERATIONS, "aam.limits.MAX_ITERATIONS")
    tol = as_number(tol, "tol", 0.0)
    if isinstance(shapes, (str, bytes)) or not hasattr(shapes, "__iter__"):
        raise ShapeError(f"shapes: expected a sequence of (N, 2) shapes, got {type(shapes).__name__}")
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
        aligned = apply_similarities(stack, fit_similarities(stack, mean))     # (each as fit_similarity's)
        new_mean = _normalise(aligned.mean(axis=0))
        new_mean = apply_similarity(new_mean, fit_similarity(new_mean, reference))
        new_mean = _normalise(new_mean)
        change = np.linalg.norm(new_mean - mean)
        mean = new_mean
        if change < tol:
            converged = True
            break
    transforms = fit_similarities(stack, mean)
    aligned = apply_similarities(stack, transforms)
    return GPAResult(mean=mean, aligned=aligned, transforms=transforms, n_iter=it, converged=converged)
