"""Composing piecewise-affine warps: Matthews & Baker's vertex rule.

An inverse-compositional fit updates its warp as ``W(shape) o W(delta)^-1``.
A piecewise-affine warp is no group, so the composition is approximated as
Matthews & Baker (2004) do: every vertex of the reference moves by
``-delta`` (in the basis of the shape increments), and is carried into the
image by the average of the affine maps of the triangles around it. That
average is linear in the current shape, so it is one precomputed sparse
matrix (:func:`vertex_affine_map`), and each composition is one compiled
pass (:func:`compose_warps`).
"""

from __future__ import annotations

import numpy as np
from .composition_loops import compose_warps

__all__ = ["vertex_affine_map", "vertex_affine_csc", "compose_warps"]


def vertex_affine_map(reference: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """``(2N, 4N)`` matrix taking a flattened shape to every vertex's mean affine.

    The linear part of the affine map of triangle ``t`` from the reference
    to a shape is ``E_t(shape) E_t(reference)^-1`` with ``E`` the matrix of
    the triangle's two edge vectors; it is linear in the shape, and so is
    its average over the triangles around each vertex. Column ``4 v + 2 i +
    j`` holds entry ``(i, j)`` of vertex ``v``'s average.
    """
    n = len(reference)
    tri = triangles
    e0 = np.stack([reference[tri[:, 1]] - reference[tri[:, 0]], reference[tri[:, 2]] - reference[tri[:, 0]]], axis=2)
    edge_inv = np.linalg.inv(e0)                                                          # (T, 2, 2)
    counts = np.bincount(tri.ravel(), minlength=n).astype(float)
    average = np.zeros((n, len(tri)))
    for k in range(3):
        average[tri[:, k], np.arange(len(tri))] += 1.0
    average /= np.maximum(counts, 1)[:, None]                                             # (N, T)
    unit = np.eye(2 * n).reshape(2 * n, n, 2)                                             # each coordinate alone
    a, b, c = unit[:, tri[:, 0]], unit[:, tri[:, 1]], unit[:, tri[:, 2]]
    affine = np.stack([b - a, c - a], axis=3) @ edge_inv                                  # (2N, T, 2, 2)
    return (average @ affine.reshape(2 * n, len(tri), 4)).reshape(2 * n, 4 * n)


def vertex_affine_csc(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The map of :func:`vertex_affine_map` (about 5% non-zero) in column-compressed form,
    ``(indptr, indices, data)`` as :func:`compose_warps` reads it."""
    columns, rows = np.nonzero(matrix.T)              # column by column, rows increasing in each
    indptr = np.concatenate([[0], np.cumsum(np.bincount(columns, minlength=matrix.shape[1]))])
    return indptr.astype(np.int64), rows.astype(np.int64), matrix[rows, columns].astype(np.float64)
