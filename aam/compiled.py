"""Small inner loops of warping and fitting, compiled with numba.

Each of these replaced a handful of numpy calls on arrays of a few thousand
values, run every iteration of every fit, where the calls' overheads and
temporaries cost more than the arithmetic. The numpy definitions they
replace are kept as the reference in the tests (``tests/test_compiled.py``).
Import this module only where a kernel is called: numba takes ~0.4 s to
import, and the first call of each kernel compiles it (cached on disk).
"""

import numpy as np
from numba import int32, njit, uint64

__all__ = ["warp_maps", "normalise_rows", "project_shapes", "shapes_of", "compose_warps", "mean_distances",
           "channel_products", "row_rms", "schur_steps", "advance_hypotheses", "gradient_orientations",
           "sample_texture", "project_out_level", "block_average", "area_resize", "similarity_scale",
           "regress_start", "crop_box", "downscale", "level_view",
           "fit_project_out"]

#: Fast-math flags: reassociation (so sums vectorise), not the no-NaN / no-inf
#: assumptions (a diverging fit shows itself by non-finite values).
FASTMATH = {"reassoc", "contract", "nsz", "arcp"}


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def warp_maps(vertices, weights, shapes, out):
    """Image positions of the frame's pixels for each of K shapes, as remap maps.

    Pixel ``p`` lies in the triangle with corners `vertices[p]` at the
    barycentric `weights[p]`; warped onto a shape it lands at the same
    barycentric combination of that shape's corners.

    Parameters
    ----------
    vertices : (P, 3) int64
    weights : (P, 3) float64
    shapes : (K, N, 2) float64
    out : (M, 2) float32, M >= K P, output
        Rows ``k P .. (k+1) P - 1`` get shape ``k``'s positions; the rest is
        set to -10 (outside any image: samples there are the border value).
    """
    n_pix = vertices.shape[0]
    for k in range(shapes.shape[0]):
        base = k * n_pix
        for p in range(n_pix):
            a, b, c = vertices[p, 0], vertices[p, 1], vertices[p, 2]
            wa, wb, wc = weights[p, 0], weights[p, 1], weights[p, 2]
            out[base + p, 0] = wa * shapes[k, a, 0] + wb * shapes[k, b, 0] + wc * shapes[k, c, 0]
            out[base + p, 1] = wa * shapes[k, a, 1] + wb * shapes[k, b, 1] + wc * shapes[k, c, 1]
    out[shapes.shape[0] * n_pix:] = -10.0


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def normalise_rows(textures, out):
    """Each row of `textures` (K, D) to zero mean and unit standard deviation.

    A constant row (standard deviation <= 1e-12) is only centred. `out` may
    be `textures` itself.
    """
    n_rows, dim = textures.shape
    for k in range(n_rows):
        total = 0.0
        for i in range(dim):
            total += textures[k, i]
        mu = total / dim
        sq = 0.0
        for i in range(dim):
            d = textures[k, i] - mu
            sq += d * d
        sd = np.sqrt(sq / dim)
        inv = 1.0 / sd if sd > 1e-12 else 1.0
        for i in range(dim):
            out[k, i] = (textures[k, i] - mu) * inv


@njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")   # a collapsed shape gives NaN
def project_shapes(shapes, c0, mean_flat, scaled_modes, unscaled_modes, n_iter, c_out, pose_out):
    """Shape coordinates and similarity nearest to each of K shapes.

    The mean is centred and the modes are orthogonal to translation, so the
    translation is the shape's centroid; then `n_iter` alternations, from
    `c0`, of the least-squares rotation-scale ``(a, b)`` taking the instance
    ``mean + c scaled_modes`` onto the centred shape ``u``, and of the
    coordinates ``c = R(a, b)^-1 u unscaled_modes``; a last ``(a, b)`` ends it.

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
    """
    n_shapes, n_points = shapes.shape[0], shapes.shape[1]
    n, dim = c0.shape[1], 2 * n_points
    u = np.empty(dim)
    v = np.empty(dim)
    inst = np.empty(dim)
    local = np.empty(dim)
    for k in range(n_shapes):
        tx, ty = 0.0, 0.0
        for i in range(n_points):
            tx += shapes[k, i, 0]
            ty += shapes[k, i, 1]
        tx, ty = tx / n_points, ty / n_points
        for i in range(n_points):
            ux, uy = shapes[k, i, 0] - tx, shapes[k, i, 1] - ty
            u[2 * i], u[2 * i + 1] = ux, uy
            v[2 * i], v[2 * i + 1] = uy, -ux          # u turned by -90 degrees
        for j in range(n):
            c_out[k, j] = c0[k, j]
        a, b = 0.0, 0.0
        for it in range(n_iter + 1):
            for i in range(dim):
                inst[i] = mean_flat[i]
            for j in range(n):
                cj = c_out[k, j]
                for i in range(dim):
                    inst[i] += cj * scaled_modes[j, i]
            su, sv, ss = 0.0, 0.0, 0.0
            for i in range(dim):
                su += inst[i] * u[i]
                sv += inst[i] * v[i]
                ss += inst[i] * inst[i]
            a, b = su / ss, sv / ss
            if it == n_iter:
                break
            r = a * a + b * b
            for i in range(dim):
                local[i] = (a * u[i] + b * v[i]) / r
            for j in range(n):
                acc = 0.0
                for i in range(dim):
                    acc += local[i] * unscaled_modes[i, j]
                c_out[k, j] = acc
        pose_out[k, 0], pose_out[k, 1], pose_out[k, 2], pose_out[k, 3] = a, b, tx, ty


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def shapes_of(c, pose, mean_flat, scaled_modes, out):
    """The shapes ``(K, N, 2)`` with coordinates `c` (K, n) under `pose` (K, 4)."""
    n_points = out.shape[1]
    for k in range(c.shape[0]):
        a, b, tx, ty = pose[k, 0], pose[k, 1], pose[k, 2], pose[k, 3]
        for i in range(n_points):
            x, y = mean_flat[2 * i], mean_flat[2 * i + 1]
            for j in range(c.shape[1]):
                x += c[k, j] * scaled_modes[j, 2 * i]
                y += c[k, j] * scaled_modes[j, 2 * i + 1]
            out[k, i, 0] = a * x - b * y + tx
            out[k, i, 1] = b * x + a * y + ty


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def compose_warps(shapes, delta, basis, affine_ptr, affine_rows, affine_values, out):
    """Matthews & Baker's composition ``W(shape) o W(delta)^-1`` for K shapes.

    Every vertex ``v`` moves by ``-A_v (delta basis)_v``, where ``A_v`` is its
    average of the affine maps of its triangles. ``A_v`` is linear in the
    shape: column ``4 v + 2 i + j`` of a sparse ``(2N, 4N)`` matrix, given
    column-compressed (`affine_ptr`, `affine_rows`, `affine_values`), holds
    its entry ``(i, j)``.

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


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def mean_distances(a, b, out):
    """``out[k]`` = mean over points of ``|a[k, i] - b[k, i]|`` for (K, N, 2) point sets."""
    for k in range(a.shape[0]):
        total = 0.0
        for i in range(a.shape[1]):
            dx, dy = a[k, i, 0] - b[k, i, 0], a[k, i, 1] - b[k, i, 1]
            total += np.sqrt(dx * dx + dy * dy)
        out[k] = total / a.shape[1]


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def channel_products(gradients, residuals, out):
    """The gradient of an appearance instance weighted by the residual.

    ``out[k, 2 p + d]`` = sum over channels ``c`` of
    ``gradients[k, (p C + c) 2 + d] residuals[k, p C + c]``: rows of
    ``(P, C, 2)`` gradients and ``(P, C)`` residuals, flattened, to ``(P, 2)``.

    Parameters
    ----------
    gradients : (K, 2 P C) float32
    residuals : (K, P C) float32
    out : (K, 2 P) float32, output
    """
    n_pix = out.shape[1] // 2
    n_ch = residuals.shape[1] // n_pix
    for k in range(gradients.shape[0]):
        g, r, o = gradients[k], residuals[k], out[k]
        for p in range(n_pix):
            gx, gy = np.float32(0.0), np.float32(0.0)
            for c in range(n_ch):
                i = p * n_ch + c
                gx += g[2 * i] * r[i]
                gy += g[2 * i + 1] * r[i]
            o[2 * p], o[2 * p + 1] = gx, gy


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def row_rms(a, out):
    """``out[k]`` = root mean square of row ``a[k]`` of a (K, D) array (float64 sums)."""
    for k in range(a.shape[0]):
        total = 0.0
        for i in range(a.shape[1]):
            total += np.float64(a[k, i]) * a[k, i]
        out[k] = np.sqrt(total / a.shape[1])


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def advance_hypotheses(idx, cost, delta, new_state, limits, point, best, base, track, geometry):
    """The bookkeeping of one fitting iteration of the active hypotheses `idx`.

    A hypothesis whose `cost` rose by more than the tolerance goes back to
    its base point with half the step; otherwise its point becomes the base
    (and the best, if lowest) with the new step `delta` and a doubled step
    length (at most 1). Then the step, times its length, is composed with
    the warp (:func:`compose_warps`), projected on the model
    (:func:`project_shapes`, two alternations), the coordinates clipped to
    +-`clip`, and the hypothesis stops: diverged (a non-finite shape, a
    scale outside 0.2-5 times the frame's, a coordinate beyond `max_coord`),
    converged (landmarks moved less than `eps` frame pixels), or converged
    at its best point (a step length below 1/16, or `patience` costs in a
    row none of which beat the best by the fraction `gain`: it circles its
    minimum).

    Parameters
    ----------
    idx : (J,) int64
        The active hypotheses, among K.
    cost, delta, new_state : (J,), (J, n_p), (J, S) float64
        What the update rule returned for them (S = 0 for a stateless rule).
    limits : tuple
        ``(tolerance, eps, ref_scale, max_coord, clip, gain, patience)``.
    point, best, base : tuple of (K, N, 2), (K, n), (K, 4), (K, S) float64
        The current, lowest-cost and last accepted ``(shapes, c, pose, state)``.
    track : tuple
        ``(best_cost (K,), last_delta (K, n_p), step_length (K,), status (K,)
        int64 [0 running/max_iter, 1 converged, 2 diverged], active (K,) bool,
        n_iter (K,) int64, costs (K, max_iter), updated (K,) bool, stalled (K,)
        int64: costs in a row without a gain)``.
    geometry : tuple
        ``(basis, affine_ptr, affine_rows, affine_values, mean_flat,
        scaled_modes, unscaled_modes)`` as in the kernels above.
    """
    tolerance, eps, ref_scale, max_coord, clip, gain, patience = limits
    shapes, c, pose, state = point
    best_shapes, best_c, best_pose, best_state = best
    base_shapes, base_c, base_pose, base_state = base
    best_cost, last_delta, step_length, status, active, n_iter, costs, updated, stalled = track
    basis, affine_ptr, affine_rows, affine_values, mean_flat, scaled_modes, unscaled_modes = geometry
    n_points, n_shape = shapes.shape[1], c.shape[1]
    step = np.empty((1, delta.shape[1]))
    new = np.empty((1, n_points, 2))
    c_new = np.empty((1, n_shape))
    pose_new = np.empty((1, 4))
    moved = np.empty(1)
    for j in range(idx.shape[0]):
        i = idx[j]
        if cost[j] < best_cost[i] * (1.0 - gain):
            stalled[i] = 0
        else:
            stalled[i] += 1
        if cost[j] > best_cost[i] * (1.0 + tolerance):       # worse: back to the base, half the step
            step_length[i] *= 0.5
            _copy_point(point, i, base, i)
            _copy(state[i], base_state[i])
        else:
            if cost[j] < best_cost[i]:
                best_cost[i] = cost[j]
                _copy_point(best, i, point, i)
                _copy(best_state[i], new_state[j])
            _copy_point(base, i, point, i)
            _copy(base_state[i], new_state[j])
            _copy(state[i], new_state[j])
            _copy(last_delta[i], delta[j])
            step_length[i] = min(1.0, 2.0 * step_length[i])
        n_iter[i] += 1
        costs[i, n_iter[i] - 1] = cost[j]
        for k in range(step.shape[1]):
            step[0, k] = last_delta[i, k] * step_length[i]
        compose_warps(shapes[i:i + 1], step, basis, affine_ptr, affine_rows, affine_values, new)
        bad = not _all_finite(new)
        if not bad:
            project_shapes(new, c[i:i + 1], mean_flat, scaled_modes, unscaled_modes, 2, c_new, pose_new)
            scale = np.hypot(pose_new[0, 0], pose_new[0, 1])
            largest = 0.0
            for k in range(n_shape):
                largest = max(largest, abs(c_new[0, k]))
            bad = (not _all_finite(c_new) or not scale >= 0.2 * ref_scale or not scale <= 5.0 * ref_scale
                   or largest > max_coord)
        updated[i] = not bad
        if bad:
            status[i] = 2
            active[i] = False
        else:
            for k in range(n_shape):
                c_new[0, k] = min(max(c_new[0, k], -clip), clip)
            shapes_of(c_new, pose_new, mean_flat, scaled_modes, new)
            mean_distances(new, shapes[i:i + 1], moved)
            _copy(shapes[i], new[0])
            _copy(c[i], c_new[0])
            _copy(pose[i], pose_new[0])
            if moved[0] * ref_scale / scale < eps:
                status[i] = 1
                active[i] = False
        if step_length[i] < 1.0 / 16 or stalled[i] >= patience:     # the best point is a minimum
            _copy(shapes[i], best_shapes[i])
            _copy(c[i], best_c[i])
            _copy(pose[i], best_pose[i])
            status[i] = 1
            active[i] = False


@njit(cache=True, nogil=True)
def _copy(dst, src):
    """``dst[...] = src`` for two C-contiguous arrays of one size, as one flat loop (a helper, so
    the many row copies of :func:`advance_hypotheses` compile once instead of at every site)."""
    d, s = dst.reshape(-1), src.reshape(-1)
    for k in range(d.shape[0]):
        d[k] = s[k]


@njit(cache=True, nogil=True)
def _copy_point(dst, i, src, j):
    """Row `i` of each of the ``(shapes, c, pose)`` arrays of `dst` from row `j` of `src`'s."""
    _copy(dst[0][i], src[0][j])
    _copy(dst[1][i], src[1][j])
    _copy(dst[2][i], src[2][j])


@njit(cache=True, nogil=True)
def _all_finite(a):
    """Whether every value of the C-contiguous array `a` is finite."""
    flat = a.reshape(-1)
    for k in range(flat.shape[0]):
        if not np.isfinite(flat[k]):
            return False
    return True


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def gradient_orientations(gray, out):
    """Image gradient orientations: ``(cos, sin)`` of the 3x3 Sobel gradient.

    The gradient of ``cv2.Sobel(gray, cv2.CV_32F, 1, 0)`` / ``(0, 1)``
    (``ksize=3``, border reflected as ``BORDER_REFLECT_101``), divided by its
    magnitude; ``(0, 0)`` where the magnitude is below 1e-3. Each row is
    first combined vertically (the smoothing ``[1, 2, 1]`` and the
    difference ``[-1, 0, 1]`` down the columns), then horizontally, so both
    passes vectorise.

    Parameters
    ----------
    gray : (H, W) float32, C-contiguous, H, W >= 2
    out : (H, W, 2) float32, C-contiguous, output
    """
    height, width = gray.shape
    tiny = np.float32(1e-3)
    two = np.float32(2.0)
    smooth = np.empty(width, np.float32)     # up + 2 mid + down, per column
    diff = np.empty(width, np.float32)       # down - up, per column
    for y in range(height):
        ya = y - 1 if y > 0 else 1
        yb = y + 1 if y < height - 1 else height - 2
        up, mid, down = gray[ya], gray[y], gray[yb]
        for x in range(width):
            smooth[x] = up[x] + two * mid[x] + down[x]
            diff[x] = down[x] - up[x]
        row = out[y].reshape(-1)
        for x in range(1, width - 1):                  # the interior, without branches (vectorised)
            gx = smooth[x + 1] - smooth[x - 1]
            gy = diff[x - 1] + two * diff[x] + diff[x + 1]
            square = gx * gx + gy * gy
            inv = np.float32(1.0) / np.sqrt(square) if square >= tiny * tiny else np.float32(0.0)
            row[2 * x], row[2 * x + 1] = gx * inv, gy * inv
        for x in (0, width - 1):                       # the first and last column, reflected
            xa = x - 1 if x > 0 else 1
            xb = x + 1 if x < width - 1 else width - 2
            gx = smooth[xb] - smooth[xa]
            gy = diff[xa] + two * diff[x] + diff[xb]
            square = gx * gx + gy * gy
            inv = np.float32(1.0) / np.sqrt(square) if square >= tiny * tiny else np.float32(0.0)
            row[2 * x], row[2 * x + 1] = gx * inv, gy * inv


@njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")   # 1 / 0 is inf, not an exception
def schur_steps(sdtsd, asd, weights, vector, shape_weight, c, sdtr, delta):
    """Gauss-Newton steps with the appearance block eliminated, for K hypotheses.

    Solves ``H delta = g`` with ``H = SD^T SD + diag(shape_weight) -
    (A SD)^T diag(weights) (A SD)`` and ``g = SD^T r - (A SD)^T (weights
    vector) + shape_weight c`` (the last on the shape coordinates, after the
    4 similarity ones), by Gaussian elimination with partial pivoting. A
    singular ``H`` gives a non-finite step (the fit then stops as diverged).

    Parameters
    ----------
    sdtsd : (K, n_p, n_p) float64
    asd : (K, m, n_p) float64
    weights : (m,) float64
    vector : (K, m) float64
    shape_weight : (n_p,) float64
    c : (K, n_p - 4) float64
    sdtr : (K, n_p) float64
    delta : (K, n_p) float64, output
    """
    n_hyp, m, n_p = asd.shape
    h = np.empty((n_p, n_p))
    g = np.empty(n_p)
    for k in range(n_hyp):
        for i in range(n_p):
            for j in range(n_p):
                h[i, j] = sdtsd[k, i, j]
            h[i, i] += shape_weight[i]
            g[i] = sdtr[k, i]
        for q in range(m):
            wq = weights[q]
            vq = wq * vector[k, q]
            for i in range(n_p):
                a = asd[k, q, i]
                g[i] -= a * vq
                wa = wq * a
                for j in range(n_p):
                    h[i, j] -= wa * asd[k, q, j]
        for i in range(4, n_p):
            g[i] += shape_weight[i] * c[k, i - 4]
        for col in range(n_p):                       # elimination with partial pivoting
            piv = col
            for i in range(col + 1, n_p):
                if abs(h[i, col]) > abs(h[piv, col]):
                    piv = i
            if piv != col:
                for j in range(n_p):
                    h[col, j], h[piv, j] = h[piv, j], h[col, j]
                g[col], g[piv] = g[piv], g[col]
            inv = 1.0 / h[col, col]
            for i in range(col + 1, n_p):
                f = h[i, col] * inv
                if f != 0.0:
                    for j in range(col + 1, n_p):
                        h[i, j] -= f * h[col, j]
                    g[i] -= f * g[col]
        for i in range(n_p - 1, -1, -1):
            acc = g[i]
            for j in range(i + 1, n_p):
                acc -= h[i, j] * delta[k, j]
            delta[k, i] = acc / h[i, i]


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def sample_texture(view, vertices, weights, shape, out):
    """The texture of one shape, bilinear with border 0: :func:`warp_maps` and ``cv2.remap`` in one pass.

    Interpolation is exact at the warped positions (OpenCV's remap rounds
    them to 1/32 pixel for some channel counts, so the two differ by up to
    that). Indices are unsigned where they cannot be negative, which spares
    numba's wrap-around test on every read (2x faster), and the loop over
    pixels is compiled apart for one and two channels (1.5x faster than a
    loop over channels inside it).

    Parameters
    ----------
    view : (H, W, C) float32, C-contiguous
    vertices, weights : (P, 3) int64, float64
    shape : (N, 2) float64
    out : (P C,) float32, output
    """
    n_pix = vertices.shape[0]
    xs, ys = np.empty(n_pix), np.empty(n_pix)
    for p in range(n_pix):
        a, b, c = vertices[p, 0], vertices[p, 1], vertices[p, 2]
        wa, wb, wc = weights[p, 0], weights[p, 1], weights[p, 2]
        xs[p] = wa * shape[a, 0] + wb * shape[b, 0] + wc * shape[c, 0]
        ys[p] = wa * shape[a, 1] + wb * shape[b, 1] + wc * shape[c, 1]
    n_ch = view.shape[2]
    if n_ch == 2:
        _bilinear(view, xs, ys, out, 2)
    elif n_ch == 1:
        _bilinear(view, xs, ys, out, 1)
    else:
        _bilinear(view, xs, ys, out, n_ch)


@njit(nogil=True, fastmath=FASTMATH, inline="always")
def _bilinear(view, xs, ys, out, n_ch):
    """Bilinear samples of `view` ((H, W, `n_ch`)) at ``(xs, ys)`` into `out`, 0 outside."""
    height, width = view.shape[0], view.shape[1]
    flat = view.reshape(-1)
    step = uint64(n_ch)
    row = uint64(width) * step
    one = np.float32(1.0)
    for p in range(xs.shape[0]):
        x, y = xs[p], ys[p]
        o = uint64(p) * step
        if 0.0 <= x < width - 1 and 0.0 <= y < height - 1:          # the 2 x 2 neighbours inside
            sx, sy = int32(x), int32(y)
            fx, fy = np.float32(x - sx), np.float32(y - sy)
            w00, w01 = (one - fy) * (one - fx), (one - fy) * fx
            w10, w11 = fy * (one - fx), fy * fx
            i = uint64(sy) * row + uint64(sx) * step
            j = i + row
            for ch in range(n_ch):
                u = uint64(ch)
                out[o + u] = w00 * flat[i + u] + w01 * flat[i + step + u] + w10 * flat[j + u] + w11 * flat[j + step + u]
        elif -1.0 < x < width and -1.0 < y < height:                # on the edge: outside counts as 0
            fx0, fy0 = np.floor(x), np.floor(y)
            sx0, sy0 = int(fx0), int(fy0)
            fx, fy = np.float32(x - fx0), np.float32(y - fy0)
            for ch in range(n_ch):
                v = np.float32(0.0)
                for dy in range(2):
                    for dx in range(2):
                        xx, yy = sx0 + dx, sy0 + dy
                        if 0 <= xx < width and 0 <= yy < height:
                            v += view[yy, xx, ch] * (fx if dx else one - fx) * (fy if dy else one - fy)
                out[o + uint64(ch)] = v
        else:                                                       # outside, or NaN
            for ch in range(n_ch):
                out[o + uint64(ch)] = 0.0


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def project_out_level(view, vertices, weights, rule, limits, point, best, base, track, geometry, trail, appearance):
    """Every iteration of a project-out fit of one hypothesis on one level.

    Each iteration is :meth:`aam.fitting.algorithms.ProjectOut.step` (the
    update and the project-out cost in one product), then
    :func:`advance_hypotheses`, then the texture at the new shape
    (:func:`sample_texture`, :func:`normalise_rows`), until the hypothesis
    stops or the iterations run out (the length of ``track``'s cost table).
    The point it stops at is evaluated too, and the level ends on the
    lowest-cost point (as :meth:`aam.fitting.fitter._Hypotheses.settle`).

    Parameters
    ----------
    view : (H, W, C) float32
        The level's feature image.
    vertices, weights : (P, 3)
        The frame's pixels, as for :func:`warp_maps`.
    rule : tuple
        ``(template (D,) float32, update_and_appearance (n_p + m, D) float32,
        pull (n_p, n) float64)``.
    limits, point, best, base, track, geometry
        As for :func:`advance_hypotheses`, with K = 1 and no state.
    trail : (max_iter, N, 2) float64, output
        The shape after every step that moved it.
    appearance : (m,) float32, output
        The appearance coordinates ``A (t - template)`` at the final point.

    Returns
    -------
    n_trail : int
        Rows of `trail` written.
    cost : float
        The final point's cost (its RMS residual after the appearance's best fit).
    """
    template, update, pull = rule
    shapes, c, pose = point[0], point[1], point[2]
    best_cost, active, updated, costs = track[0], track[4], track[7], track[6]
    n_p, dim = pull.shape[0], template.shape[0]
    n_app = update.shape[0] - n_p
    idx = np.zeros(1, np.int64)
    cost = np.empty(1)
    delta = np.empty((1, n_p))
    no_state = np.empty((1, 0))
    raw = np.empty((1, dim), np.float32)
    e = np.empty(dim, np.float32)
    best_appearance = np.zeros(n_app, np.float32)
    out = np.empty(update.shape[0], np.float32)
    n_trail = 0
    for it in range(costs.shape[1] + 1):
        if it > 0:
            if not active[0]:
                break
            if cost[0] < best_cost[0]:                  # advance_hypotheses makes this point the best
                _copy(best_appearance, out[n_p:])
            advance_hypotheses(idx, cost, delta, no_state, limits, point, best, base, track, geometry)
            if updated[0]:
                _copy(trail[n_trail], shapes[0])
                n_trail += 1
        sample_texture(view, vertices, weights, shapes[0], raw[0])
        normalise_rows(raw, raw)
        sq = 0.0
        for i in range(dim):
            e[i] = raw[0, i] - template[i]
            sq += np.float64(e[i]) * e[i]
        out[:] = np.dot(update, e)
        ae = 0.0
        for i in range(n_p, out.shape[0]):
            ae += np.float64(out[i]) * out[i]
        for k in range(n_p):
            total = np.float64(out[k])
            for j in range(pull.shape[1]):
                total += pull[k, j] * c[0, j]
            delta[0, k] = total
        cost[0] = np.sqrt(max(sq / dim - ae / dim, 0.0))
    if cost[0] > best_cost[0]:                           # end on the lowest-cost point
        _copy_point(point, 0, best, 0)
        _copy(appearance, best_appearance)
        return n_trail, best_cost[0]
    _copy(appearance, out[n_p:])
    return n_trail, cost[0]


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def block_average(rows, x0, k, scale, out):
    """Means of `k` x `k` pixel blocks, times `scale`: ``cv2.INTER_AREA`` at 1/k, from any dtype.

    Block ``(i, j)`` covers ``rows[i k : (i + 1) k, x0 + j k : x0 + (j + 1) k]``.
    `rows` is passed whole-width (a C-contiguous slice of rows) and the
    columns are offset by `x0`, which keeps the reads contiguous and
    vectorised (a column slice would not be). Each block row is summed down
    the columns first, then across, unrolled for k = 2, 3, 4 (2-5x faster
    than a loop over k). NaN and inf propagate.

    Parameters
    ----------
    rows : (H, W) array, C-contiguous, any real dtype; H >= k * out rows
    x0, k : int
    scale : float
    out : (h, w) float32, output; ``x0 + k w <= W``
    """
    height, width = out.shape
    kk = uint64(k)
    n = uint64(width) * kk
    column = np.empty(n, np.float32)          # one block row summed down the columns
    norm = np.float32(scale / (k * k))
    start = uint64(x0)
    one, two, three = uint64(1), uint64(2), uint64(3)
    for i in range(height):
        first = rows[uint64(i) * kk]
        for x in range(n):
            column[x] = np.float32(first[start + x])
        for dy in range(1, k):
            row = rows[uint64(i) * kk + uint64(dy)]
            for x in range(n):
                column[x] += np.float32(row[start + x])
        o = out[i]
        if k == 2:
            for j in range(width):
                b = uint64(j) * kk
                o[j] = (column[b] + column[b + one]) * norm
        elif k == 3:
            for j in range(width):
                b = uint64(j) * kk
                o[j] = (column[b] + column[b + one] + column[b + two]) * norm
        elif k == 4:
            for j in range(width):
                b = uint64(j) * kk
                o[j] = (column[b] + column[b + one] + column[b + two] + column[b + three]) * norm
        else:
            for j in range(width):
                total = np.float32(0.0)
                for dx in range(k):
                    total += column[uint64(j) * kk + uint64(dx)]
                o[j] = total * norm


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def _area_taps(n_src, n_out):
    """Per output pixel, the source pixels its box ``[j s, (j + 1) s)`` (``s = n_src / n_out``)
    overlaps and the overlaps' lengths over ``s``; padded with consecutive indices of weight 0,
    clipped to the last pixel."""
    scale = n_src / n_out
    taps = int(np.ceil(scale)) + 1
    index = np.zeros((n_out, taps), np.uint64)
    weight = np.zeros((n_out, taps), np.float32)
    for j in range(n_out):
        lo, hi = j * scale, min((j + 1) * scale, float(n_src))
        i = int(np.floor(lo))
        for t in range(taps):
            index[j, t] = uint64(min(i + t, n_src - 1))
            if i + t < hi:
                weight[j, t] = (min(hi, i + t + 1.0) - max(lo, float(i + t))) / scale
    return index, weight


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def area_resize(src, out):
    """``cv2.resize(src, out.shape[::-1], interpolation=cv2.INTER_AREA)`` for a reduction (out no larger).

    Each output pixel is the mean of `src` over its box, by exact overlaps
    (the same values as OpenCV's to float rounding); rows are combined
    first (vectorised), then columns, with three taps unrolled for
    reductions of less than 2x (3x faster than OpenCV's general path).

    Parameters
    ----------
    src : (H, W) float32, C-contiguous
    out : (h, w) float32, output; h <= H, w <= W
    """
    height, width = src.shape
    h, w = out.shape
    xi, xw = _area_taps(width, w)
    yi, yw = _area_taps(height, h)
    taps = xi.shape[1]
    line = np.zeros(width + taps, np.float32)          # one output row's mix of source rows, zero-padded
    for i in range(h):
        line[:width] = 0.0
        for t in range(yi.shape[1]):
            wt = yw[i, t]
            row = src[yi[i, t]]
            for x in range(width):
                line[x] += wt * row[x]
        o = out[i]
        if taps == 3:
            for j in range(w):
                x = xi[j, 0]
                o[j] = xw[j, 0] * line[x] + xw[j, 1] * line[x + uint64(1)] + xw[j, 2] * line[x + uint64(2)]
        else:
            for j in range(w):
                total = np.float32(0.0)
                for t in range(taps):
                    total += xw[j, t] * line[xi[j, 0] + uint64(t)]
                o[j] = total


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def similarity_scale(source, target):
    """The scale of the least-squares similarity taking points `source` onto `target` ((N, 2) each)."""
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


@njit(cache=True, nogil=True, fastmath=FASTMATH, error_model="numpy")
def regress_start(view, vertices, weights, template, stages, basis, geometry, c, pose):
    """A start moved by every stage of a start regression (:class:`aam.start_regression.StartRegressor`).

    Each stage samples the normalised texture at the shape of `c` under
    `pose` (:func:`sample_texture`, :func:`normalise_rows`), less
    `template`; maps it to the landmarks' displacement in the model frame,
    as coordinates on `basis` (``x R[:-1] + R[-1]``); moves the model-frame
    instance by it, back under `pose`; and projects the result
    (:func:`project_shapes`, two alternations from the current `c`) to give
    the next `c` and `pose`.

    Parameters
    ----------
    view : (H, W, C) float32
    vertices, weights : (P, 3)
    template : (D,) float32
    stages : (S, D + 1, r) float32
    basis : (2N, r) float64
        The displacement directions the stages' outputs are coordinates on.
    geometry : tuple
        ``(mean_flat (2N,), scaled_modes (n, 2N), unscaled_modes (2N, n))`` float64.
    c, pose : (1, n), (1, 4) float64, updated in place
    """
    mean_flat, scaled_modes, unscaled_modes = geometry
    dim, n_points, rank = template.shape[0], mean_flat.shape[0] // 2, basis.shape[1]
    shape = np.empty((1, n_points, 2))
    raw = np.empty((1, dim), np.float32)
    x = np.empty(dim, np.float32)
    c_new = np.empty_like(c)
    for k in range(stages.shape[0]):
        R = stages[k]
        shapes_of(c, pose, mean_flat, scaled_modes, shape)
        sample_texture(view, vertices, weights, shape[0], raw[0])
        normalise_rows(raw, raw)
        for i in range(dim):
            x[i] = raw[0, i] - template[i]
        move = np.dot(x, R[:dim])
        a, b, tx, ty = pose[0, 0], pose[0, 1], pose[0, 2], pose[0, 3]
        for i in range(n_points):
            px, py = mean_flat[2 * i], mean_flat[2 * i + 1]
            for j in range(c.shape[1]):
                px += c[0, j] * scaled_modes[j, 2 * i]
                py += c[0, j] * scaled_modes[j, 2 * i + 1]
            for r in range(rank):
                step = np.float64(move[r] + R[dim, r])
                px += basis[2 * i, r] * step
                py += basis[2 * i + 1, r] * step
            shape[0, i, 0] = a * px - b * py + tx
            shape[0, i, 1] = b * px + a * py + ty
        project_shapes(shape, c, mean_flat, scaled_modes, unscaled_modes, 2, c_new, pose)
        _copy(c, c_new)


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def crop_box(points, pad_sizes, pad_pixels, width, height):
    """``(x0, y0, x1, y1)``: the bounding box of `points` grown by `pad_sizes` times its
    larger side plus `pad_pixels`, clipped to a `width` x `height` image; the whole image
    when less than 2 x 2 pixels of the box are on it."""
    lo_x, lo_y, hi_x, hi_y = np.inf, np.inf, -np.inf, -np.inf
    for i in range(points.shape[0]):
        lo_x, hi_x = min(lo_x, points[i, 0]), max(hi_x, points[i, 0])
        lo_y, hi_y = min(lo_y, points[i, 1]), max(hi_y, points[i, 1])
    pad = pad_sizes * max(hi_x - lo_x, hi_y - lo_y) + pad_pixels
    x0, y0 = int(max(0.0, np.floor(lo_x - pad))), int(max(0.0, np.floor(lo_y - pad)))
    x1 = int(min(float(width), np.ceil(hi_x + pad) + 1.0))
    y1 = int(min(float(height), np.ceil(hi_y + pad) + 1.0))
    if x1 - x0 < 2 or y1 - y0 < 2:          # (almost) entirely off the image
        return 0, 0, width, height
    return x0, y0, x1, y1


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def downscale(rows, x0, width, factor):
    """:func:`aam.features.downscale` of ``rows[:, x0:x0 + width]`` by `factor` (< 1).

    `rows` is C-contiguous float32 (a slice of whole rows). Returns the
    reduced image (a new C-contiguous float32 array) and the per-axis
    factors ``(fx, fy)`` applied.
    """
    h, w = rows.shape[0], width
    k = int(np.floor(1.0 / factor + 1e-9))
    if k >= 2 and h >= 2 * k and w >= 2 * k:
        h, w = h // k * k, w // k * k
        image = np.empty((h // k, w // k), np.float32)
        block_average(rows, x0, k, 1.0, image)
    else:
        image = np.ascontiguousarray(rows[:, x0:x0 + w])
    nw, nh = max(2, int(np.round(w * factor))), max(2, int(np.round(h * factor)))
    if nw != image.shape[1] or nh != image.shape[0]:
        small = np.empty((nh, nw), np.float32)
        area_resize(image, small)
        image = small
    return image, nw / w, nh / h


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def level_view(gray, shape, mean, ref_scale, pad_sizes, pad_pixels, igo):
    """A level's view of `gray` around `shape`: cropped, downscaled so the face's scale is at
    most `ref_scale` (the frame's), and as IGO features when `igo`.

    Parameters
    ----------
    gray : (H, W) float32, C-contiguous
    shape : (N, 2) float64, in `gray`'s pixels
    mean : (N, 2) float64
        The model's mean shape (the face's scale is that of the similarity from it).
    ref_scale, pad_sizes, pad_pixels : float
        The frame's scale; the crop's margin (:func:`crop_box`).
    igo : bool

    Returns
    -------
    view : (h, w, C) float32
        C = 2 with `igo`, else 1 (the gray levels).
    x0, y0 : int
        The crop's corner in `gray`.
    fx, fy : float
        The factors applied: point ``p`` of `gray` is ``(p - (x0, y0) + 0.5) * (fx, fy) - 0.5`` in the view.
    """
    f = min(1.0, ref_scale / max(similarity_scale(mean, shape), 1e-9))
    x0, y0, x1, y1 = crop_box(shape, pad_sizes, pad_pixels, gray.shape[1], gray.shape[0])
    rows = gray[y0:y1]
    if f >= 0.999:
        small, fx, fy = np.ascontiguousarray(rows[:, x0:x1]), 1.0, 1.0
    else:
        small, fx, fy = downscale(rows, x0, x1 - x0, f)
    h, w = small.shape
    if igo:
        view = np.empty((h, w, 2), np.float32)
        gradient_orientations(small, view)
    else:
        view = small.reshape(h, w, 1)
    return view, x0, y0, fx, fy


@njit(cache=True, nogil=True, fastmath=FASTMATH)
def fit_project_out(gray, start, mean, view_pads, igo, levels, regression, max_iter, outputs):
    """A whole project-out fit of one hypothesis, coarse to fine, in `gray`'s pixels
    (what :func:`aam.fitting.fitter.fit` does for ``method="poic"`` and one start).

    Each level makes its view (:func:`level_view`), moves the coarsest
    level's start by the start regression when there is one
    (:func:`regress_start`), projects the shape on the level's modes from
    the previous level's coordinates, and runs :func:`project_out_level`;
    the fit stops at a level that diverged.

    Parameters
    ----------
    gray : (H, W) float32
    start : (N, 2) float64
    mean : (N, 2) float64
    view_pads : (float, float)
        The views' margin (:func:`crop_box`).
    igo : bool
    levels : tuple, coarse to fine, of tuples
        ``(ref_scale, vertices, weights, template, update_and_appearance,
        pull, geometry, limits)`` as for :func:`project_out_level`.
    regression : tuple
        ``(stages, basis, geometry)`` as for :func:`regress_start` (no
        stages: no regression).
    max_iter : int
    outputs : tuple
        ``shape (N, 2)``, ``regressed (N, 2)``, ``c (n,)`` (the finest
        level's), ``n_iter (L,)``, ``status (L,)``, ``costs (L, max_iter)``,
        ``trails (L, max_iter, N, 2)`` (each level's shape after every step
        that moved it, the last replaced by the level's end), ``n_trail (L,)``,
        ``cost (1,)``,
        ``appearance (m,)`` (the finest level's), all written; shapes in
        `gray`'s pixels.

    Returns
    -------
    int
        The levels run.
    """
    shape_out, regressed, c_out, n_iter_out, status_out, costs_out, trails, n_trail_out, cost_out, app_out = outputs
    stages, basis, reg_geometry = regression
    n_points = start.shape[0]
    shape = start.copy()
    c_prev = np.zeros(0)
    n_run = 0
    for li in range(len(levels)):
        ref_scale, vertices, weights, template, update, pull, geometry, limits = levels[li]
        view, x0, y0, fx, fy = level_view(gray, shape, mean, ref_scale, view_pads[0], view_pads[1], igo)
        s0 = np.empty((1, n_points, 2))
        for i in range(n_points):
            s0[0, i, 0] = (shape[i, 0] - x0 + 0.5) * fx - 0.5
            s0[0, i, 1] = (shape[i, 1] - y0 + 0.5) * fy - 0.5
        if li == 0 and len(stages) > 0:
            mean_r, scaled_r, unscaled_r = reg_geometry
            c_r, pose_r = np.zeros((1, scaled_r.shape[0])), np.empty((1, 4))
            project_shapes(s0, np.zeros((1, scaled_r.shape[0])), mean_r, scaled_r, unscaled_r, 2, c_r, pose_r)
            regress_start(view, vertices, weights, template, stages, basis, reg_geometry, c_r, pose_r)
            shapes_of(c_r, pose_r, mean_r, scaled_r, s0)
            for i in range(n_points):
                regressed[i, 0] = (s0[0, i, 0] + 0.5) / fx - 0.5 + x0
                regressed[i, 1] = (s0[0, i, 1] + 0.5) / fy - 0.5 + y0
        mean_flat, scaled_modes, unscaled_modes = geometry[4], geometry[5], geometry[6]
        n_shape, n_p = scaled_modes.shape[0], pull.shape[0]
        c0 = np.zeros((1, n_shape))
        for j in range(min(n_shape, c_prev.shape[0])):
            c0[0, j] = c_prev[j]
        c, pose = np.empty((1, n_shape)), np.empty((1, 4))
        project_shapes(s0, c0, mean_flat, scaled_modes, unscaled_modes, 2, c, pose)
        shapes = np.empty((1, n_points, 2))
        shapes_of(c, pose, mean_flat, scaled_modes, shapes)
        state = np.zeros((1, 0))
        point = (shapes, c, pose, state)
        best = (shapes.copy(), c.copy(), pose.copy(), state.copy())
        base = (shapes.copy(), c.copy(), pose.copy(), state.copy())
        status = np.zeros(1, np.int64)
        n_iter = np.zeros(1, np.int64)
        cost_table = np.zeros((1, max_iter))
        track = (np.full(1, np.inf), np.zeros((1, n_p)), np.ones(1), status, np.ones(1, np.bool_), n_iter,
                 cost_table, np.zeros(1, np.bool_), np.zeros(1, np.int64))
        trail = np.empty((max(max_iter, 1), n_points, 2))
        appearance = np.empty(update.shape[0] - n_p, np.float32)
        n_trail, cost = project_out_level(view, vertices, weights, (template, update, pull), limits, point, best,
                                          base, track, geometry, trail, appearance)
        for i in range(n_points):
            shape[i, 0] = (shapes[0, i, 0] + 0.5) / fx - 0.5 + x0
            shape[i, 1] = (shapes[0, i, 1] + 0.5) / fy - 0.5 + y0
        for t in range(n_trail):
            for i in range(n_points):
                trails[li, t, i, 0] = (trail[t, i, 0] + 0.5) / fx - 0.5 + x0
                trails[li, t, i, 1] = (trail[t, i, 1] + 0.5) / fy - 0.5 + y0
        if n_trail > 0:                      # a level's trail ends where the level ended (its best point)
            _copy(trails[li, n_trail - 1], shape)
        n_trail_out[li] = n_trail
        n_iter_out[li] = n_iter[0]
        status_out[li] = status[0]
        for t in range(n_iter[0]):
            costs_out[li, t] = cost_table[0, t]
        c_prev = c[0].copy()
        n_run = li + 1
        if li == len(levels) - 1:
            _copy(c_out, c[0])
            cost_out[0] = cost
            _copy(app_out, appearance)
        if status[0] == 2:
            for j in range(min(c_out.shape[0], n_shape)):
                c_out[j] = c[0, j]
            break
    _copy(shape_out, shape)
    return n_run
