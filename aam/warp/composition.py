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
import scipy.sparse

from ..jit import kernel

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
    csc = scipy.sparse.csc_matrix(matrix)
    return csc.indptr.astype(np.int64), csc.indices.astype(np.int64), csc.data.astype(np.float64)


@kernel
def compose_warps(shapes, delta, basis, affine_ptr, affine_rows, affine_values, out):
    """Matthews & Baker's composition ``W(shape) o W(delta)^-1`` for K shapes.

    Every vertex ``v`` moves by ``-A_v (delta basis)_v``, where ``A_v`` is its
    average of the affine maps of its triangles, read from the sparse map of
    :func:`vertex_affine_map` given column-compressed (:func:`vertex_affine_csc`).

    Parameters
    ----------
    shapes : (K, N, 2) float64
    delta : (K, n_p) float64
    basis : (n_p, 2N) float64
    affine_ptr, affine_rows, affine_values
        The matrix in CSC form.
    out : (K, N, 2) float64, output
    """
    n_shapes, n_points = shapes.shape[0], shapes.shape[1]
    step = np.empty(2 * n_points)
    entry = np.empty(4)
    for k in range(n_shapes):
        flat = shapes[k].reshape(2 * n_points)          # row r of the map is coordinate r of the shape
        for i in range(2 * n_points):
            step[i] = 0.0
        for p in range(delta.shape[1]):
            dp = delta[k, p]
            for i in range(2 * n_points):
                step[i] += dp * basis[p, i]
        for v in range(n_points):
            for q in range(4):
                acc = 0.0
                for idx in range(affine_ptr[4 * v + q], affine_ptr[4 * v + q + 1]):
                    acc += affine_values[idx] * flat[affine_rows[idx]]
                entry[q] = acc
            sx, sy = step[2 * v], step[2 * v + 1]
            out[k, v, 0] = shapes[k, v, 0] - (entry[0] * sx + entry[1] * sy)
            out[k, v, 1] = shapes[k, v, 1] - (entry[2] * sx + entry[3] * sy)
