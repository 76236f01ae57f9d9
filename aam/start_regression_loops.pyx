"""The compiled loop of :mod:`aam.start_regression`: every stage of a start regression, on one start.

A ``c_`` function (no GIL, for other compiled loops: ``cimport`` it from
``aam.start_regression_loops``) and a Python function of the same name
without the prefix, which :mod:`aam.start_regression` exports. Each stage's
map is a plain loop the compiler vectorises (a BLAS ``sgemv`` from SciPy
would cost every process the import of scipy.linalg, 0.2-0.6 s).
"""

from libc.stdint cimport int64_t
from libc.stdlib cimport free, malloc

import numpy as np

from aam.shape_model_loops cimport c_project_shapes, c_shapes_of
from aam.texture_model_loops cimport c_normalise_rows
from aam.warp.sampling_loops cimport c_sample_texture_at


cdef void c_regress_start(const float[:, :, ::1] view, const int64_t[:, ::1] vertices, const double[:, ::1] weights,
                          const float[::1] template, const float[:, :, ::1] stages, const double[:, ::1] basis,
                          const double[::1] mean_flat, const double[:, ::1] scaled_modes,
                          const double[:, ::1] unscaled_modes, double[:, ::1] c, double[:, ::1] pose,
                          double[:, :, ::1] shape, float[:, ::1] raw, double[:, ::1] c_new) noexcept nogil:
    c_regress_start_at(&view[0, 0, 0], view.shape[0], view.shape[1], view.shape[2], vertices, weights, template,
                       stages, basis, mean_flat, scaled_modes, unscaled_modes, c, pose, shape, raw, c_new)


cdef void c_regress_start_at(const float* flat, Py_ssize_t height, Py_ssize_t width, Py_ssize_t n_ch,
                             const int64_t[:, ::1] vertices, const double[:, ::1] weights,
                             const float[::1] template, const float[:, :, ::1] stages, const double[:, ::1] basis,
                             const double[::1] mean_flat, const double[:, ::1] scaled_modes,
                             const double[:, ::1] unscaled_modes, double[:, ::1] c, double[:, ::1] pose,
                             double[:, :, ::1] shape, float[:, ::1] raw, double[:, ::1] c_new) noexcept nogil:
    cdef Py_ssize_t dim = template.shape[0], rank = basis.shape[1]
    cdef Py_ssize_t n_points = mean_flat.shape[0] // 2, n = c.shape[1], k, i, j, r
    cdef float xi
    cdef const float* row
    cdef double a, b, tx, ty, px, py, step
    cdef float* x = <float*> malloc((dim + rank) * sizeof(float))
    cdef float* move = x + dim
    if x == NULL:
        return
    for k in range(stages.shape[0]):
        c_shapes_of(c, pose, mean_flat, scaled_modes, shape)
        c_sample_texture_at(flat, height, width, n_ch, vertices, weights, shape[0], &raw[0, 0])
        c_normalise_rows(raw, raw)
        for i in range(dim):
            x[i] = raw[0, i] - template[i]
        # move = x R[:dim], R (dim, rank): rows of R added up, weighted by x
        for r in range(rank):
            move[r] = 0.0
        for i in range(dim):
            xi = x[i]
            row = &stages[k, i, 0]
            for r in range(rank):
                move[r] += xi * row[r]
        a = pose[0, 0]
        b = pose[0, 1]
        tx = pose[0, 2]
        ty = pose[0, 3]
        for i in range(n_points):
            px = mean_flat[2 * i]
            py = mean_flat[2 * i + 1]
            for j in range(n):
                px = px + c[0, j] * scaled_modes[j, 2 * i]
                py = py + c[0, j] * scaled_modes[j, 2 * i + 1]
            for r in range(rank):
                step = <double> (move[r] + stages[k, dim, r])
                px = px + basis[2 * i, r] * step
                py = py + basis[2 * i + 1, r] * step
            shape[0, i, 0] = a * px - b * py + tx
            shape[0, i, 1] = b * px + a * py + ty
        c_project_shapes(shape, c, mean_flat, scaled_modes, unscaled_modes, 2, c_new, pose)
        for j in range(n):
            c[0, j] = c_new[0, j]
    free(x)


def regress_start(const float[:, :, ::1] view, const int64_t[:, ::1] vertices, const double[:, ::1] weights,
                  const float[::1] template, const float[:, :, ::1] stages, const double[:, ::1] basis, geometry,
                  double[:, ::1] c, double[:, ::1] pose):
    """A start moved by every stage of a start regression (:class:`~aam.start_regression.StartRegressor`).

    Each stage samples the normalised texture at the shape of `c` under
    `pose` (:func:`~aam.warp.sampling.sample_texture`,
    :func:`~aam.texture_model.normalise_rows`), less `template`; maps it to
    the landmarks' displacement in the model frame, as coordinates on
    `basis` (``x R[:-1] + R[-1]``); moves the model-frame instance by it,
    back under `pose`; and projects the result
    (:func:`~aam.shape_model.project_shapes`, two alternations from the
    current `c`) to give the next `c` and `pose`.

    Parameters
    ----------
    view : (H, W, C) float32
    vertices, weights : (P, 3) int64, float64
    template : (D,) float32
    stages : (S, D + 1, r) float32
    basis : (2N, r) float64
        The displacement directions the stages' outputs are coordinates on.
    geometry : tuple
        ``(mean_flat (2N,), scaled_modes (n, 2N), unscaled_modes (2N, n))`` float64.
    c, pose : (1, n), (1, 4) float64, updated in place

    All arrays C-contiguous.
    """
    cdef const double[::1] mean_flat = geometry[0]
    cdef const double[:, ::1] scaled_modes = geometry[1]
    cdef const double[:, ::1] unscaled_modes = geometry[2]
    cdef double[:, :, ::1] shape = np.empty((1, mean_flat.shape[0] // 2, 2))
    cdef float[:, ::1] raw = np.empty((1, template.shape[0]), np.float32)
    cdef double[:, ::1] c_new = np.empty((1, c.shape[1]))
    with nogil:
        c_regress_start(view, vertices, weights, template, stages, basis, mean_flat, scaled_modes, unscaled_modes,
                        c, pose, shape, raw, c_new)


def stage_features(list views, const int64_t[:, ::1] vertices, const double[:, ::1] weights,
                   const float[::1] template, const float[:, :, ::1] stages, const double[:, ::1] basis, geometry,
                   double[:, ::1] c, double[:, ::1] pose, float[:, ::1] out):
    """For each of K starts: `stages` applied (as :func:`regress_start`; none for a ``(0, D + 1, r)``
    array), then its features where it arrived, the training data of the next stage.

    Parameters
    ----------
    views : list of K (H, W, C) or (H, W) arrays
        Each start's view (made float32, C-contiguous and 3-D here when it is not).
    vertices, weights, template, stages, basis, geometry
        As :func:`regress_start`.
    c, pose : (K, n), (K, 4) float64, updated in place
    out : (K, D + 1) float32, output
        Row ``k``: the normalised texture at start ``k``'s shape less `template`, then 1.

    All arrays C-contiguous.
    """
    cdef const double[::1] mean_flat = geometry[0]
    cdef const double[:, ::1] scaled_modes = geometry[1]
    cdef const double[:, ::1] unscaled_modes = geometry[2]
    cdef Py_ssize_t dim = template.shape[0], k, i
    cdef double[:, :, ::1] shape = np.empty((1, mean_flat.shape[0] // 2, 2))
    cdef float[:, ::1] raw = np.empty((1, dim), np.float32)
    cdef double[:, ::1] c_new = np.empty((1, c.shape[1]))
    cdef Py_ssize_t n = c.shape[0]
    if len(views) != n or pose.shape[0] != n or out.shape[0] != n or out.shape[1] != dim + 1:
        raise ValueError("stage_features: views, c, pose and out disagree in length or width")
    # each view's pixels and size, read here, so the loop over the starts runs without the GIL throughout
    # (taken once a start, it made two threads' batches wait on each other and on the Python around them)
    held = [np.ascontiguousarray(v if v.ndim == 3 else v[:, :, None], dtype=np.float32) for v in views]
    cdef const float** pixels = <const float**> malloc(max(n, 1) * sizeof(float*))
    cdef Py_ssize_t* sizes = <Py_ssize_t*> malloc(max(n, 1) * 3 * sizeof(Py_ssize_t))
    cdef const float[:, :, ::1] view
    if pixels == NULL or sizes == NULL:
        free(pixels)
        free(sizes)
        raise MemoryError("stage_features: no memory for the views' table")
    try:
        for k in range(n):
            view = held[k]
            if view.shape[0] < 1 or view.shape[1] < 1 or view.shape[2] < 1:
                raise ValueError(f"stage_features: views[{k}] is empty")
            pixels[k] = &view[0, 0, 0]
            sizes[3 * k], sizes[3 * k + 1], sizes[3 * k + 2] = view.shape[0], view.shape[1], view.shape[2]
        with nogil:
            for k in range(n):
                if stages.shape[0] > 0:
                    c_regress_start_at(pixels[k], sizes[3 * k], sizes[3 * k + 1], sizes[3 * k + 2], vertices,
                                       weights, template, stages, basis, mean_flat, scaled_modes, unscaled_modes,
                                       c[k:k + 1], pose[k:k + 1], shape, raw, c_new)
                c_shapes_of(c[k:k + 1], pose[k:k + 1], mean_flat, scaled_modes, shape)
                c_sample_texture_at(pixels[k], sizes[3 * k], sizes[3 * k + 1], sizes[3 * k + 2], vertices, weights,
                                    shape[0], &raw[0, 0])
                c_normalise_rows(raw, raw)
                for i in range(dim):
                    out[k, i] = raw[0, i] - template[i]
                out[k, dim] = 1.0
    finally:
        free(pixels)
        free(sizes)
