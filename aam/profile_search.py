"""The inner loop of the Active Shape Model search, compiled with numba.

An ASM iteration does little arithmetic (a few hundred short profiles and a
shape projection) but, written with numpy, needs some seventy array calls,
whose overheads made up most of its time. Here it is compiled over plain
arrays: :func:`search` (where each landmark wants to go), :func:`fit_shape`
(the plausible shape explaining that) and :func:`search_level` (their
iterations on one pyramid level). :mod:`aam.asm` holds the model, the math
in numpy form (:func:`aam.asm.normalised_profiles`), the hypotheses and the
coarse-to-fine loop. Tests check that both forms agree.

Points are complex numbers ``x + iy``; a similarity ``z -> a z + t`` is the
pair of complex ``(a, t)``.
"""

import numpy as np
from numba import njit

from .compiled import FASTMATH as _FAST

_TINY = 1e-9


@njit(cache=True, nogil=True)
def row_normals(z, rot, point, prev, nxt, n_isolated):
    """Unit sampling direction of every profile row.

    Contour rows take the normal of the chord between their neighbours (the
    tangent turned by +90 degrees); the isolated points' two rows take the
    pose rotation `rot` and `rot` turned by 90 degrees.
    """
    n_contour = prev.shape[0]
    out = np.empty(point.shape[0], dtype=np.complex128)
    for r in range(point.shape[0]):
        if r < n_contour:
            n = 1j * (z[nxt[r]] - z[prev[r]])
            size = abs(n)
            out[r] = n / size if size > _TINY else rot
        elif r < n_contour + n_isolated:
            out[r] = rot
        else:
            out[r] = 1j * rot
    return out


@njit(cache=True, nogil=True, inline="always")
def _bilinear(image, x, y):
    """Bilinear sample of `image` at ``(x, y)``, edges replicated."""
    h, w = image.shape
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    ix, iy = int(x0), int(y0)
    ix0, ix1 = min(max(ix, 0), w - 1), min(max(ix + 1, 0), w - 1)
    iy0, iy1 = min(max(iy, 0), h - 1), min(max(iy + 1, 0), h - 1)
    top = (1.0 - fx) * image[iy0, ix0] + fx * image[iy0, ix1]
    bottom = (1.0 - fx) * image[iy1, ix0] + fx * image[iy1, ix1]
    return (1.0 - fy) * top + fy * bottom


@njit(cache=True, nogil=True)
def sample_strips(image, z, normals, half):
    """Gray levels at offsets ``-half+1/2 .. half-1/2`` along each row's normal.

    Parameters
    ----------
    image : (H, W) float32
    z : (R,) complex
        The landmark of each row.
    normals : (R,) complex
    half : int

    Returns
    -------
    (R, 2 half) float64
    """
    out = np.empty((z.shape[0], 2 * half))
    for r in range(z.shape[0]):
        for j in range(2 * half):
            q = z[r] + (j - (half - 0.5)) * normals[r]
            out[r, j] = _bilinear(image, q.real, q.imag)
    return out


@njit(cache=True, nogil=True, fastmath=_FAST)
def search(image, z, rot, point, prev, nxt, n_isolated, k, mean, icov, move, weight):
    """One profile search: where along its normal each landmark wants to go.

    For every row, the normalised derivative profiles at offsets ``-k..k`` are
    compared with the row's model by ``f(d) = (g_d - mean)^T icov (g_d - mean)``;
    the best offset is refined by the parabola through it and its neighbours.

    Parameters
    ----------
    image : (H, W) float32
        The pyramid level.
    z : (N,) complex
        Current landmarks on that level.
    rot : complex
        Unit rotation of the pose (for the isolated points' axes).
    point, prev, nxt, n_isolated
        The rows (:func:`aam.asm.profile_rows`).
    k : int
    mean : (R, L) float64
    icov : (R, L, L) float64
    move : (N,) complex, output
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
    n_rows, length = mean.shape
    n_off = 2 * k + 1
    half = k + (length + 1) // 2
    normals = row_normals(z, rot, point, prev, nxt, n_isolated)
    g = np.empty(2 * half - 1)
    diff = np.empty((n_off, length))
    cost = np.empty(n_off)
    count = np.zeros(z.shape[0])
    move[:] = 0.0
    weight[:] = 0.0
    center, far = 0.0, 0
    for r in range(n_rows):
        n, zp = normals[r], z[point[r]]
        previous = 0.0
        for j in range(2 * half):                 # derivatives fall on the integer offsets
            q = zp + (j - (half - 0.5)) * n
            value = _bilinear(image, q.real, q.imag)
            if j > 0:
                g[j - 1] = value - previous
            previous = value
        for d in range(n_off):                    # the normalised profile at offset d - k, minus the mean
            total = 0.0
            for i in range(length):
                total += abs(g[d + i])
            scale = 1.0 / max(total, _TINY)
            for i in range(length):
                diff[d, i] = g[d + i] * scale - mean[r, i]
        cost[:] = 0.0                             # f(d) = diff_d^T icov diff_d
        for i in range(length):
            for d in range(n_off):
                acc = 0.0
                for j in range(length):
                    acc += icov[r, i, j] * diff[d, j]
                cost[d] += diff[d, i] * acc
        best = 0
        for d in range(1, n_off):
            if cost[d] < cost[best]:
                best = d
        delta = 0.0
        if 0 < best < 2 * k:
            curv = cost[best - 1] - 2.0 * cost[best] + cost[best + 1]
            if curv > _TINY:
                delta = min(max(0.5 * (cost[best - 1] - cost[best + 1]) / curv, -0.5), 0.5)
        p = point[r]
        move[p] += (best - k + delta) * n
        weight[p] += 1.0 / (1.0 + cost[best] / length)
        count[p] += 1.0
        center += np.sqrt(max(cost[k], 0.0))
        if abs(best - k) > 0.5 * k:
            far += 1
    for p in range(z.shape[0]):
        if count[p] > 0:
            weight[p] /= count[p]
    return center / n_rows, far / n_rows


@njit(cache=True, nogil=True)
def similarity(src, dst, w):
    """Weighted least-squares similarity ``(a, t)`` taking `src` onto `dst`.

    `w` need not sum to 1. A degenerate `src` (all weight on one point)
    gives ``a = nan``.
    """
    total = w.sum()
    ms, md = 0j, 0j
    for i in range(src.shape[0]):
        ms += w[i] * src[i]
        md += w[i] * dst[i]
    ms, md = ms / total, md / total
    num, den = 0j, 0.0
    for i in range(src.shape[0]):
        s = src[i] - ms
        num += w[i] * (s.conjugate() * (dst[i] - md))
        den += w[i] * (s.real * s.real + s.imag * s.imag)
    if not den > 1e-300 * total:
        return complex(np.nan, np.nan), md
    a = num / den
    return a, md - a * ms


@njit(cache=True, nogil=True, fastmath=_FAST)
def model_points(mean, modes, sigmas, c):
    """``mean + sum_k c_k sigma_k mode_k``: the shape with coordinates `c`."""
    out = mean.copy()
    flat = out.view(np.float64)                   # x0, y0, x1, y1, ... as the modes are laid out
    for k in range(c.shape[0]):
        ck = c[k] * sigmas[k]
        for j in range(flat.shape[0]):
            flat[j] += ck * modes[k, j]
    return out


@njit(cache=True, nogil=True, fastmath=_FAST)
def fit_shape(target, w, c, mean, modes, sigmas, shrink, bound, n_alt):
    """Pose and shape coordinates explaining the points `target`.

    Alternates `n_alt` times: the `w`-weighted similarity ``(a, t)`` from the
    model shape ``mean + sum_k c_k sigma_k mode_k`` onto `target`; then, in
    the model frame, ``c_k = shrink_k <mode_k, (target - t) / a - mean>`` (the
    MAP estimate under the Gaussian prior, the modes being orthonormal),
    scaled back into the ball ``|c| <= bound``. A last similarity fits the
    final shape.

    Parameters
    ----------
    target : (N,) complex
    w : (N,) float64
    c : (K,) float64
        Start coordinates.
    mean : (N,) complex
    modes : (K, 2N) float64
        Orthonormal modes, ``x0, y0, x1, y1, ...``.
    sigmas : (K,) float64
    shrink : (K,) float64
    bound : float
    n_alt : int

    Returns
    -------
    c : (K,) float64
    a, t : complex
    points : (N,) complex
        ``a shape(c) + t``.
    """
    c = c.copy()
    local = np.empty_like(mean)
    flat = local.view(np.float64)
    for _ in range(n_alt):
        a, t = similarity(model_points(mean, modes, sigmas, c), target, w)
        inv = 1.0 / a
        for i in range(mean.shape[0]):
            local[i] = (target[i] - t) * inv - mean[i]
        norm = 0.0
        for k in range(c.shape[0]):
            acc = 0.0
            for j in range(flat.shape[0]):
                acc += modes[k, j] * flat[j]
            c[k] = shrink[k] * acc
            norm += c[k] * c[k]
        norm = np.sqrt(norm)
        if norm > bound:
            c *= bound / norm
    model = model_points(mean, modes, sigmas, c)
    a, t = similarity(model, target, w)
    for i in range(model.shape[0]):
        model[i] = a * model[i] + t
    return c, a, t, model


#: Status codes of :func:`search_level`, and the names FitResult uses for them.
MAX_ITER, CONVERGED, DIVERGED = 0, 1, 2
STATUS_NAMES = ("max_iter", "converged", "diverged")


@njit(cache=True, nogil=True)
def search_level(image, z, c, a, t, point, prev, nxt, n_isolated, k, mean, icov, mean_shape, modes, sigmas,
                 shrink, bound, max_iter, eps, scale_range, path, costs):
    """The iterations of one pyramid level: search, fit the shape, repeat.

    Each iteration moves the landmarks by :func:`search` and explains the
    moved points by :func:`fit_shape` (match-weighted). The level ends after
    `max_iter` iterations, when fewer than 10% of the rows want to move by
    more than ``k / 2`` (Cootes et al.), or when the mean landmark motion is
    below `eps` pixels; it fails when the pose leaves ``|a|`` in
    `scale_range` or stops being finite (the last good state is kept).

    Parameters
    ----------
    image : (H, W) float32
    z : (N,) complex
        Landmarks on the level, ``a shape(c) + t``.
    c : (K,) float64
    a, t : complex
    point, prev, nxt, n_isolated, k, mean, icov
        As for :func:`search`.
    mean_shape, modes, sigmas, shrink, bound
        As for :func:`fit_shape`.
    max_iter : int
    eps : float
    scale_range : (2,) float64
        Bounds of a plausible ``|a|``.
    path : (max_iter, N) complex, output
        The landmarks after every iteration.
    costs : (max_iter,) float64, output
        The mean profile distance of staying put, before every iteration.

    Returns
    -------
    c, a, t, z
        The final state.
    n_iter : int
    status : int
        :data:`MAX_ITER`, :data:`CONVERGED` or :data:`DIVERGED`.
    """
    n = z.shape[0]
    move = np.empty(n, dtype=np.complex128)
    weight = np.empty(n)
    target = np.empty(n, dtype=np.complex128)
    for it in range(max_iter):
        center, far = search(image, z, a / abs(a), point, prev, nxt, n_isolated, k, mean, icov, move, weight)
        costs[it] = center
        for i in range(n):
            target[i] = z[i] + move[i]
        c_new, a_new, t_new, z_new = fit_shape(target, weight, c, mean_shape, modes, sigmas, shrink, bound, 1)
        size = abs(a_new)
        if not (np.isfinite(size) and np.isfinite(t_new.real) and np.isfinite(t_new.imag)
                and scale_range[0] < size < scale_range[1]):
            return c, a, t, z, it + 1, DIVERGED
        motion = 0.0
        for i in range(n):
            motion += abs(z_new[i] - z[i])
        c, a, t, z = c_new, a_new, t_new, z_new
        path[it] = z
        if far < 0.1 or motion / n < eps:
            return c, a, t, z, it + 1, CONVERGED
    return c, a, t, z, max_iter, MAX_ITER
