"""The compiled loops of :mod:`aam.shape_model`: the projection on the shape modes every fitting step makes.

Each loop is a ``c_`` function (no GIL, for other compiled loops: ``cimport``
it from ``aam.shape_model_loops``) and a Python function of the same name
without the prefix, which :mod:`aam.shape_model` exports. Divisions follow
IEEE rules (``cdivision``): a collapsed shape gives NaN, not an exception.
"""

from libc.stdlib cimport free, malloc


cdef void c_project_shapes(const double[:, :, ::1] shapes, const double[:, ::1] c0, const double[::1] mean_flat,
                           const double[:, ::1] scaled_modes, const double[:, ::1] unscaled_modes,
                           Py_ssize_t n_iter, double[:, ::1] c_out, double[:, ::1] pose_out) noexcept nogil:
    cdef Py_ssize_t n_shapes = shapes.shape[0], n_points = shapes.shape[1]
    cdef Py_ssize_t n = c0.shape[1], dim = 2 * n_points
    cdef Py_ssize_t k, i, j, it
    cdef double tx, ty, ux, uy, a = 0.0, b = 0.0, su, sv, ss, r, cj, li
    cdef double* u = <double*> malloc(4 * dim * sizeof(double))
    cdef double* v = u + dim
    cdef double* inst = v + dim
    cdef double* local = inst + dim
    if u == NULL:
        return
    for k in range(n_shapes):
        tx = 0.0
        ty = 0.0
        for i in range(n_points):
            tx += shapes[k, i, 0]
            ty += shapes[k, i, 1]
        tx = tx / n_points
        ty = ty / n_points
        for i in range(n_points):
            ux = shapes[k, i, 0] - tx
            uy = shapes[k, i, 1] - ty
            u[2 * i] = ux
            u[2 * i + 1] = uy
            v[2 * i] = uy                       # u turned by -90 degrees
            v[2 * i + 1] = -ux
        for j in range(n):
            c_out[k, j] = c0[k, j]
        a = 0.0
        b = 0.0
        for it in range(n_iter + 1):
            for i in range(dim):
                inst[i] = mean_flat[i]
            for j in range(n):
                cj = c_out[k, j]
                for i in range(dim):
                    inst[i] += cj * scaled_modes[j, i]
            su = 0.0
            sv = 0.0
            ss = 0.0
            for i in range(dim):
                su += inst[i] * u[i]
                sv += inst[i] * v[i]
                ss += inst[i] * inst[i]
            a = su / ss
            b = sv / ss
            if it == n_iter:
                break
            r = a * a + b * b
            for i in range(dim):
                local[i] = (a * u[i] + b * v[i]) / r
            for j in range(n):
                c_out[k, j] = 0.0
            for i in range(dim):                # c = local unscaled_modes, row by row (vectorised)
                li = local[i]
                for j in range(n):
                    c_out[k, j] += li * unscaled_modes[i, j]
        pose_out[k, 0] = a
        pose_out[k, 1] = b
        pose_out[k, 2] = tx
        pose_out[k, 3] = ty
    free(u)


cdef void c_shapes_of(const double[:, ::1] c, const double[:, ::1] pose, const double[::1] mean_flat,
                      const double[:, ::1] scaled_modes, double[:, :, ::1] out) noexcept nogil:
    cdef Py_ssize_t n_points = out.shape[1], k, i, j
    cdef double a, b, tx, ty, x, y
    for k in range(c.shape[0]):
        a = pose[k, 0]
        b = pose[k, 1]
        tx = pose[k, 2]
        ty = pose[k, 3]
        for i in range(n_points):
            x = mean_flat[2 * i]
            y = mean_flat[2 * i + 1]
            for j in range(c.shape[1]):
                x = x + c[k, j] * scaled_modes[j, 2 * i]
                y = y + c[k, j] * scaled_modes[j, 2 * i + 1]
            out[k, i, 0] = a * x - b * y + tx
            out[k, i, 1] = b * x + a * y + ty


def project_shapes(const double[:, :, ::1] shapes, const double[:, ::1] c0, const double[::1] mean_flat,
                   const double[:, ::1] scaled_modes, const double[:, ::1] unscaled_modes, Py_ssize_t n_iter,
                   double[:, ::1] c_out, double[:, ::1] pose_out):
    """Shape coordinates and similarity nearest to each of K shapes.

    The mean is centred and the modes are orthogonal to translation, so the
    translation is the shape's centroid; then `n_iter` alternations, from
    `c0`, of the least-squares rotation-scale ``(a, b)`` taking the instance
    ``mean + c scaled_modes`` onto the centred shape ``u``, and of the
    coordinates ``c = R(a, b)^-1 u unscaled_modes``; a last ``(a, b)`` ends it.
    A collapsed shape gives NaN.

    Parameters
    ----------
    shapes : (K, N, 2) float64
    c0 : (K, n) float64
    mean_flat : (2N,) float64
    scaled_modes : (n, 2N) float64
        ``c -> offsets``.
    unscaled_modes : (2N, n) float64
        ``offsets -> c``.
    n_iter : int
    c_out : (K, n) float64, output
    pose_out : (K, 4) float64, output
        ``(a, b, tx, ty)``.

    All arrays C-contiguous.
    """
    with nogil:
        c_project_shapes(shapes, c0, mean_flat, scaled_modes, unscaled_modes, n_iter, c_out, pose_out)


def shapes_of(const double[:, ::1] c, const double[:, ::1] pose, const double[::1] mean_flat,
              const double[:, ::1] scaled_modes, double[:, :, ::1] out):
    """The shapes ``(K, N, 2)`` with coordinates `c` (K, n) under `pose` (K, 4), into `out`
    (float64, C-contiguous)."""
    c_shapes_of(c, pose, mean_flat, scaled_modes, out)
