"""The compiled loop of :mod:`aam.warp.composition`: Matthews & Baker's vertex rule for K shapes.

A ``c_`` function (no GIL, for other compiled loops: ``cimport`` it from
``aam.warp.composition_loops``) and a Python function of the same name
without the prefix, which :mod:`aam.warp.composition` exports.
"""

from libc.stdint cimport int64_t
from libc.stdlib cimport free, malloc


cdef void c_compose_warps(const double[:, :, ::1] shapes, const double[:, ::1] delta, const double[:, ::1] basis,
                          const int64_t[::1] affine_ptr, const int64_t[::1] affine_rows,
                          const double[::1] affine_values, double[:, :, ::1] out) noexcept nogil:
    cdef Py_ssize_t n_shapes = shapes.shape[0], n_points = shapes.shape[1], k, i, p, v, q
    cdef int64_t idx
    cdef double dp, acc, sx, sy
    cdef double entry[4]
    cdef const double* flat
    cdef double* step = <double*> malloc(2 * n_points * sizeof(double))
    if step == NULL:
        return
    for k in range(n_shapes):
        flat = &shapes[k, 0, 0]                 # row r of the map is coordinate r of the shape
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
            sx = step[2 * v]
            sy = step[2 * v + 1]
            out[k, v, 0] = shapes[k, v, 0] - (entry[0] * sx + entry[1] * sy)
            out[k, v, 1] = shapes[k, v, 1] - (entry[2] * sx + entry[3] * sy)
    free(step)


def compose_warps(const double[:, :, ::1] shapes, const double[:, ::1] delta, const double[:, ::1] basis,
                  const int64_t[::1] affine_ptr, const int64_t[::1] affine_rows, const double[::1] affine_values,
                  double[:, :, ::1] out):
    """Matthews & Baker's composition ``W(shape) o W(delta)^-1`` for K shapes.

    Every vertex ``v`` moves by ``-A_v (delta basis)_v``, where ``A_v`` is its
    average of the affine maps of its triangles, read from the sparse map of
    :func:`~aam.warp.composition.vertex_affine_map` given column-compressed
    (:func:`~aam.warp.composition.vertex_affine_csc`).

    Parameters
    ----------
    shapes : (K, N, 2) float64
    delta : (K, n_p) float64
    basis : (n_p, 2N) float64
    affine_ptr, affine_rows, affine_values
        The matrix in CSC form (int64, int64, float64).
    out : (K, N, 2) float64, output

    All arrays C-contiguous.
    """
    with nogil:
        c_compose_warps(shapes, delta, basis, affine_ptr, affine_rows, affine_values, out)
