"""The compiled loops of :mod:`aam.asm.search`: the profile search, the shape fit, one level's iterations.

Each loop is a ``c_`` function (no GIL; :func:`c_model_points` and
:func:`c_fit_shape` can be ``cimport``-ed from ``aam.asm.search_loops``) and a
Python function of the same name without the prefix, which
:mod:`aam.asm.search` exports. The wrappers allocate every array the loops
write, so the loops themselves neither allocate nor touch Python objects.
"""

from libc.math cimport fabs, hypot, isfinite, sqrt

import numpy as np

from aam.asm.profiles_loops cimport c_TINY, c_bilinear_replicated, c_row_normals, pixel
from aam.geometry_loops cimport c_fit_weighted_similarity

from aam.asm.profiles_loops import image_pixels

#: Status codes of search_level (aam.asm.search.MAX_ITER, CONVERGED, DIVERGED).
cdef enum:
    STATUS_MAX_ITER = 0
    STATUS_CONVERGED = 1
    STATUS_DIVERGED = 2


cdef inline Py_ssize_t search_scratch(Py_ssize_t n_rows, Py_ssize_t n_points, Py_ssize_t k,
                                      Py_ssize_t length) noexcept nogil:
    """Doubles of working memory :func:`c_search` needs: normals, derivatives, differences, costs, counts."""
    cdef Py_ssize_t n_off = 2 * k + 1, half = k + (length + 1) // 2
    return 2 * n_rows + (2 * half - 1) + n_off * length + n_off + n_points


cdef void c_search(const pixel[:, ::1] image, const double[:, ::1] points, double cos_r, double sin_r,
                   const Py_ssize_t[::1] point, const Py_ssize_t[::1] prev, const Py_ssize_t[::1] nxt,
                   Py_ssize_t n_isolated, Py_ssize_t k, const double[:, ::1] mean, const double[:, :, ::1] icov,
                   double[:, ::1] move, double[::1] weight, double* scratch, double* result) noexcept nogil:
    """One profile search; ``result`` gets ``(center, far)``; `scratch` holds :func:`search_scratch` doubles."""
    cdef Py_ssize_t n_rows = mean.shape[0], length = mean.shape[1], n_points = points.shape[0]
    cdef Py_ssize_t n_off = 2 * k + 1, half = k + (length + 1) // 2
    cdef double* normals = scratch
    cdef double* g = normals + 2 * n_rows
    cdef double* diff = g + (2 * half - 1)
    cdef double* cost = diff + n_off * length
    cdef double* count = cost + n_off
    cdef Py_ssize_t r, j, d, i, best, p, far = 0
    cdef double nx, ny, px, py, previous, t, value, total, scale, acc, delta, curv, step, center = 0.0
    c_row_normals(points, cos_r, sin_r, point, prev, nxt, n_isolated, normals)
    for p in range(n_points):
        count[p] = 0.0
        move[p, 0] = 0.0
        move[p, 1] = 0.0
        weight[p] = 0.0
    for r in range(n_rows):
        nx, ny = normals[2 * r], normals[2 * r + 1]
        px, py = points[point[r], 0], points[point[r], 1]
        previous = 0.0
        for j in range(2 * half):                 # derivatives fall on the integer offsets
            t = j - (half - 0.5)
            value = c_bilinear_replicated(image, px + t * nx, py + t * ny)
            if j > 0:
                g[j - 1] = value - previous
            previous = value
        for d in range(n_off):                    # the normalised profile at offset d - k, minus the mean
            total = 0.0
            for i in range(length):
                total += fabs(g[d + i])
            scale = 1.0 / max(total, c_TINY)
            for i in range(length):
                diff[d * length + i] = g[d + i] * scale - mean[r, i]
        for d in range(n_off):
            cost[d] = 0.0
        for i in range(length):                   # f(d) = diff_d^T icov diff_d
            for d in range(n_off):
                acc = 0.0
                for j in range(length):
                    acc += icov[r, i, j] * diff[d * length + j]
                cost[d] += diff[d * length + i] * acc
        best = 0
        for d in range(1, n_off):
            if cost[d] < cost[best]:
                best = d
        delta = 0.0
        if 0 < best < 2 * k:
            curv = cost[best - 1] - 2.0 * cost[best] + cost[best + 1]
            if curv > c_TINY:
                delta = min(max(0.5 * (cost[best - 1] - cost[best + 1]) / curv, -0.5), 0.5)
        p = point[r]
        step = best - k + delta
        move[p, 0] += step * nx
        move[p, 1] += step * ny
        weight[p] += 1.0 / (1.0 + cost[best] / length)
        count[p] += 1.0
        center += sqrt(max(cost[k], 0.0))
        if fabs(<double>(best - k)) > 0.5 * k:
            far += 1
    for p in range(n_points):
        if count[p] > 0:
            weight[p] /= count[p]
    result[0] = center / n_rows
    result[1] = <double>far / n_rows


cdef void c_model_points(const double[:, ::1] mean, const double[:, ::1] modes, const double[::1] sigmas,
                         const double[::1] c, double[:, ::1] out) noexcept nogil:
    cdef Py_ssize_t i, j, kk, n = mean.shape[0]
    cdef double ck
    cdef double* flat                             # x0, y0, x1, y1, ... as the modes are laid out
    if n == 0:
        return
    flat = &out[0, 0]
    for i in range(n):
        out[i, 0] = mean[i, 0]
        out[i, 1] = mean[i, 1]
    for kk in range(c.shape[0]):
        ck = c[kk] * sigmas[kk]
        for j in range(2 * n):
            flat[j] += ck * modes[kk, j]


cdef void c_fit_shape(const double[:, ::1] target, const double[::1] w, const double[::1] c_start,
                      const double[:, ::1] mean, const double[:, ::1] modes, const double[::1] sigmas,
                      const double[::1] shrink, double bound, Py_ssize_t n_alt, double[::1] c, double* pose,
                      double[:, ::1] points, double* local) noexcept nogil:
    """:func:`fit_shape` from `c_start` into `c`, `pose` (4) and `points`; `local` holds 2N doubles
    (`c` may be `c_start`)."""
    cdef Py_ssize_t alt, i, j, kk, n = mean.shape[0], n_modes = c.shape[0]
    cdef double a, b, tx, ty, d, u, v, x, y, acc, norm
    cdef double p[4]
    for kk in range(n_modes):
        c[kk] = c_start[kk]
    for alt in range(n_alt):
        c_model_points(mean, modes, sigmas, c, points)        # the model shape, for now
        c_fit_weighted_similarity(points, target, w, p)
        a, b, tx, ty = p[0], p[1], p[2], p[3]
        d = a * a + b * b
        for i in range(n):
            u, v = target[i, 0] - tx, target[i, 1] - ty
            local[2 * i] = (a * u + b * v) / d - mean[i, 0]
            local[2 * i + 1] = (a * v - b * u) / d - mean[i, 1]
        norm = 0.0
        for kk in range(n_modes):
            acc = 0.0
            for j in range(2 * n):
                acc += modes[kk, j] * local[j]
            c[kk] = shrink[kk] * acc
            norm += c[kk] * c[kk]
        norm = sqrt(norm)
        if norm > bound:
            for kk in range(n_modes):
                c[kk] *= bound / norm
    c_model_points(mean, modes, sigmas, c, points)
    c_fit_weighted_similarity(points, target, w, pose)
    a, b, tx, ty = pose[0], pose[1], pose[2], pose[3]
    for i in range(n):
        x, y = points[i, 0], points[i, 1]
        points[i, 0] = a * x - b * y + tx
        points[i, 1] = b * x + a * y + ty


cdef int c_search_level(const pixel[:, ::1] image, double[:, ::1] points, double[::1] c, double* pose,
                        const Py_ssize_t[::1] point, const Py_ssize_t[::1] prev, const Py_ssize_t[::1] nxt,
                        Py_ssize_t n_isolated, Py_ssize_t k, const double[:, ::1] mean,
                        const double[:, :, ::1] icov, const double[:, ::1] mean_shape, const double[:, ::1] modes,
                        const double[::1] sigmas, const double[::1] shrink, double bound, Py_ssize_t max_iter,
                        double eps, double scale_lo, double scale_hi, double[:, :, ::1] path, double[::1] costs,
                        double[:, ::1] target, double[:, ::1] points_new, double[::1] c_new,
                        double[:, ::1] move, double[::1] weight, double* scratch,
                        Py_ssize_t* n_iter) noexcept nogil:
    """:func:`search_level` on the state `points`, `c`, `pose` (updated in place); returns the status and
    puts the iterations done in `n_iter`. `scratch` holds :func:`search_scratch` + 2N doubles."""
    cdef Py_ssize_t it, i, kk, n = points.shape[0], n_modes = c.shape[0]
    cdef double size, motion
    cdef double result[2]
    cdef double pose_new[4]
    cdef double* local = scratch + search_scratch(mean.shape[0], n, k, mean.shape[1])
    for it in range(max_iter):
        size = hypot(pose[0], pose[1])
        c_search(image, points, pose[0] / size, pose[1] / size, point, prev, nxt, n_isolated, k, mean, icov,
                 move, weight, scratch, result)
        costs[it] = result[0]
        for i in range(n):
            target[i, 0] = points[i, 0] + move[i, 0]
            target[i, 1] = points[i, 1] + move[i, 1]
        c_fit_shape(target, weight, c, mean_shape, modes, sigmas, shrink, bound, 1, c_new, pose_new, points_new,
                    local)
        size = hypot(pose_new[0], pose_new[1])
        if not (isfinite(size) and isfinite(pose_new[2]) and isfinite(pose_new[3])
                and scale_lo < size < scale_hi):
            n_iter[0] = it + 1
            return STATUS_DIVERGED
        motion = 0.0
        for i in range(n):
            motion += hypot(points_new[i, 0] - points[i, 0], points_new[i, 1] - points[i, 1])
        for kk in range(n_modes):
            c[kk] = c_new[kk]
        for i in range(4):
            pose[i] = pose_new[i]
        for i in range(n):
            points[i, 0] = points_new[i, 0]
            points[i, 1] = points_new[i, 1]
            path[it, i, 0] = points[i, 0]
            path[it, i, 1] = points[i, 1]
        if result[1] < 0.1 or motion / n < eps:
            n_iter[0] = it + 1
            return STATUS_CONVERGED
    n_iter[0] = max_iter
    return STATUS_MAX_ITER


# -- the Python functions ---------------------------------------------------------------

cdef inline object floats(object array):
    return np.ascontiguousarray(array, dtype=np.float64)


cdef inline object indices(object array):
    return np.ascontiguousarray(array, dtype=np.intp)


def search(image, points, rotation, point, prev, nxt, Py_ssize_t n_isolated, Py_ssize_t k, mean, icov,
           double[:, ::1] move, double[::1] weight):
    """One profile search: where along its normal each landmark wants to go.

    For every row, the normalised derivative profiles at offsets ``-k..k`` are
    compared with the row's model by ``f(d) = (g_d - mean)^T icov (g_d - mean)``;
    the best offset is refined by the parabola through it and its neighbours.

    Parameters
    ----------
    image : (H, W) float32 or float64
        The pyramid level.
    points : (N, 2) float64
        Current landmarks on that level.
    rotation : (2,) float64
        Unit ``(cos, sin)`` of the pose (for the isolated points' axes).
    point, prev, nxt, n_isolated
        The rows (:func:`aam.asm.profiles.profile_rows`).
    k : int
    mean : (R, L) float64
    icov : (R, L, L) float64
    move : (N, 2) float64, output
        Sum of the moves of each landmark's rows.
    weight : (N,) float64, output
        Mean match quality ``1 / (1 + f / L)`` of each landmark's rows.

    Returns
    -------
    center : float
        Mean ``sqrt(f(0))`` over the rows (the cost of staying).
    far : float
        Fraction of rows whose best offset is more than ``k / 2`` away.
    """
    cdef const float[:, ::1] image32
    cdef const double[:, ::1] image64
    cdef const double[:, ::1] at = floats(points), mean_ = floats(mean)
    cdef const double[:, :, ::1] icov_ = floats(icov)
    cdef const Py_ssize_t[::1] point_ = indices(point), prev_ = indices(prev), nxt_ = indices(nxt)
    cdef double[::1] scratch = np.empty(search_scratch(mean_.shape[0], at.shape[0], k, mean_.shape[1]))
    cdef double result[2]
    cdef double cos_r, sin_r
    rotation = np.asarray(rotation, dtype=np.float64)
    cos_r, sin_r = rotation[0], rotation[1]
    image = image_pixels(image)
    if image.dtype == np.float64:
        image64 = image
        with nogil:
            c_search(image64, at, cos_r, sin_r, point_, prev_, nxt_, n_isolated, k, mean_, icov_, move, weight,
                     &scratch[0], result)
    else:
        image32 = image
        with nogil:
            c_search(image32, at, cos_r, sin_r, point_, prev_, nxt_, n_isolated, k, mean_, icov_, move, weight,
                     &scratch[0], result)
    return result[0], result[1]


def model_points(mean, modes, sigmas, c):
    """``mean + sum_k c_k sigma_k mode_k``: the shape ``(N, 2)`` with coordinates `c`."""
    cdef const double[:, ::1] mean_ = floats(mean)
    cdef double[:, ::1] out = np.empty((mean_.shape[0], 2))
    c_model_points(mean_, floats(modes), floats(sigmas), floats(c), out)
    return np.asarray(out)


def fit_shape(target, w, c, mean, modes, sigmas, shrink, double bound, Py_ssize_t n_alt):
    """Pose and shape coordinates explaining the points `target`.

    Alternates `n_alt` times: the `w`-weighted similarity from the model
    shape ``mean + sum_k c_k sigma_k mode_k`` onto `target`; then, in the
    model frame, ``c_k = shrink_k <mode_k, pose^-1(target) - mean>`` (the MAP
    estimate under the Gaussian prior, the modes being orthonormal), scaled
    back into the ball ``|c| <= bound``. A last similarity fits the final
    shape.

    Parameters
    ----------
    target : (N, 2) float64
    w : (N,) float64
    c : (K,) float64
        Start coordinates.
    mean : (N, 2) float64
    modes : (K, 2N) float64
        Orthonormal modes, ``x0, y0, x1, y1, ...``.
    sigmas, shrink : (K,) float64
    bound : float
    n_alt : int

    Returns
    -------
    c : (K,) float64
    pose : (4,) float64
        ``(a, b, tx, ty)``.
    points : (N, 2) float64
        The shape of `c` under `pose`.
    """
    cdef const double[:, ::1] mean_ = floats(mean)
    cdef const double[::1] c_start = floats(c)
    cdef double[::1] c_out = np.empty(c_start.shape[0])
    cdef double[::1] pose = np.empty(4)
    cdef double[:, ::1] points = np.empty((mean_.shape[0], 2))
    cdef double[::1] local = np.empty(2 * mean_.shape[0] + 1)
    c_fit_shape(floats(target), floats(w), c_start, mean_, floats(modes), floats(sigmas), floats(shrink), bound,
                n_alt, c_out, &pose[0], points, &local[0])
    return np.asarray(c_out), np.asarray(pose), np.asarray(points)


def search_level(image, points, c, pose, point, prev, nxt, Py_ssize_t n_isolated, Py_ssize_t k, mean, icov,
                 mean_shape, modes, sigmas, shrink, double bound, Py_ssize_t max_iter, double eps, scale_range,
                 double[:, :, ::1] path, double[::1] costs):
    """The iterations of one pyramid level: search, fit the shape, repeat.

    Each iteration moves the landmarks by :func:`search` and explains the
    moved points by :func:`fit_shape` (match-weighted). The level ends after
    `max_iter` iterations, when fewer than 10% of the rows want to move by
    more than ``k / 2`` (Cootes et al.), or when the mean landmark motion is
    below `eps` pixels; it fails when the pose's scale leaves `scale_range`
    or stops being finite (the last good state is kept).

    Parameters
    ----------
    image : (H, W) float32 or float64
    points : (N, 2) float64
        Landmarks on the level, the shape of `c` under `pose`.
    c : (K,) float64
    pose : (4,) float64
    point, prev, nxt, n_isolated, k, mean, icov
        As for :func:`search`.
    mean_shape, modes, sigmas, shrink, bound
        As for :func:`fit_shape`.
    max_iter : int
    eps : float
    scale_range : (2,) float64
        Bounds of a plausible scale.
    path : (max_iter, N, 2) float64, output
        The landmarks after every iteration.
    costs : (max_iter,) float64, output
        The mean profile distance of staying put, before every iteration.

    Returns
    -------
    c, pose, points
        The final state (new arrays).
    n_iter : int
    status : int
        :data:`~aam.asm.search.MAX_ITER`, :data:`~aam.asm.search.CONVERGED` or
        :data:`~aam.asm.search.DIVERGED`.
    """
    cdef const float[:, ::1] image32
    cdef const double[:, ::1] image64
    cdef double[:, ::1] state = np.array(points, dtype=np.float64, order="C")
    cdef double[::1] c_state = np.array(c, dtype=np.float64)
    cdef double[::1] pose_state = np.array(pose, dtype=np.float64)
    cdef Py_ssize_t n = state.shape[0], n_modes = c_state.shape[0]
    cdef const double[:, ::1] mean_ = floats(mean), mean_shape_ = floats(mean_shape), modes_ = floats(modes)
    cdef const double[:, :, ::1] icov_ = floats(icov)
    cdef const double[::1] sigmas_ = floats(sigmas), shrink_ = floats(shrink)
    cdef const Py_ssize_t[::1] point_ = indices(point), prev_ = indices(prev), nxt_ = indices(nxt)
    # the working arrays, views of one allocation: target, points_new, move (2N each), weight (N), c_new (K),
    # then the scratch of c_search_level
    cdef Py_ssize_t start = 7 * n + n_modes
    cdef double[::1] work = np.empty(start + search_scratch(mean_.shape[0], n, k, mean_.shape[1]) + 2 * n + 1)
    cdef double[:, ::1] target = np.asarray(work[:2 * n]).reshape(n, 2)
    cdef double[:, ::1] points_new = np.asarray(work[2 * n:4 * n]).reshape(n, 2)
    cdef double[:, ::1] move = np.asarray(work[4 * n:6 * n]).reshape(n, 2)
    cdef double[::1] weight = work[6 * n:7 * n]
    cdef double[::1] c_new = work[7 * n:start]
    cdef Py_ssize_t n_iter = 0
    cdef int status
    scale_range = np.asarray(scale_range, dtype=np.float64)
    cdef double lo = scale_range[0], hi = scale_range[1]
    image = image_pixels(image)
    if image.dtype == np.float64:
        image64 = image
        with nogil:
            status = c_search_level(image64, state, c_state, &pose_state[0], point_, prev_, nxt_, n_isolated, k,
                                    mean_, icov_, mean_shape_, modes_, sigmas_, shrink_, bound, max_iter, eps, lo,
                                    hi, path, costs, target, points_new, c_new, move, weight,
                                    &work[start], &n_iter)
    else:
        image32 = image
        with nogil:
            status = c_search_level(image32, state, c_state, &pose_state[0], point_, prev_, nxt_, n_isolated, k,
                                    mean_, icov_, mean_shape_, modes_, sigmas_, shrink_, bound, max_iter, eps, lo,
                                    hi, path, costs, target, points_new, c_new, move, weight,
                                    &work[start], &n_iter)
    return np.asarray(c_state), np.asarray(pose_state), np.asarray(state), n_iter, status
