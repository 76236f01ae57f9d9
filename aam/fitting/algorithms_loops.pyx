"""The compiled loops of :mod:`aam.fitting.algorithms`: the appearance-aware rules' per-pixel products and solves.

Each loop is a ``c_`` function (no GIL) and a Python function of the same
name without the prefix, which :mod:`aam.fitting.algorithms` exports.
Divisions follow IEEE rules (``cdivision``): a singular system gives a
non-finite step, not an exception.
"""

from libc.math cimport fabs, sqrt
from libc.stdlib cimport free, malloc

ctypedef fused real:
    float
    double


cdef void c_channel_products(const float[:, ::1] gradients, const float[:, ::1] residuals,
                             float[:, ::1] out) noexcept nogil:
    cdef Py_ssize_t n_pix = out.shape[1] // 2, n_ch, k, p, c, i
    cdef float gx, gy
    cdef const float* g
    cdef const float* r
    if n_pix == 0:
        return
    n_ch = residuals.shape[1] // n_pix
    for k in range(gradients.shape[0]):
        g = &gradients[k, 0]
        r = &residuals[k, 0]
        for p in range(n_pix):
            gx = 0.0
            gy = 0.0
            for c in range(n_ch):
                i = p * n_ch + c
                gx += g[2 * i] * r[i]
                gy += g[2 * i + 1] * r[i]
            out[k, 2 * p] = gx
            out[k, 2 * p + 1] = gy


DEF LANES = 16      # partial sums: independent chains, so the float64 sum runs at full width


cdef void c_row_rms(const real[:, ::1] a, double[::1] out) noexcept nogil:
    cdef Py_ssize_t dim = a.shape[1], n_full = dim - dim % LANES, k, i, j
    cdef double total, v
    cdef double part[LANES]
    cdef const real* row
    for k in range(a.shape[0]):
        row = &a[k, 0]
        for j in range(LANES):
            part[j] = 0.0
        for i in range(0, n_full, LANES):
            for j in range(LANES):
                v = row[i + j]
                part[j] += v * v
        total = 0.0
        for j in range(LANES):
            total += part[j]
        for i in range(n_full, dim):
            v = row[i]
            total += v * v
        out[k] = sqrt(total / dim)


cdef void c_schur_steps(const double[:, :, ::1] sdtsd, const double[:, :, ::1] asd, const double[::1] weights,
                        const double[:, ::1] vector, const double[::1] shape_weight, const double[:, ::1] c,
                        const double[:, ::1] sdtr, double[:, ::1] delta) noexcept nogil:
    cdef Py_ssize_t n_hyp = asd.shape[0], m = asd.shape[1], n_p = asd.shape[2], k, i, j, q, col, piv
    cdef double wq, vq, a, wa, inv, f, acc, t
    cdef double* h = <double*> malloc((n_p * n_p + n_p) * sizeof(double))
    cdef double* g = h + n_p * n_p
    if h == NULL:
        return
    for k in range(n_hyp):
        for i in range(n_p):
            for j in range(n_p):
                h[i * n_p + j] = sdtsd[k, i, j]
            h[i * n_p + i] += shape_weight[i]
            g[i] = sdtr[k, i]
        for q in range(m):
            wq = weights[q]
            vq = wq * vector[k, q]
            for i in range(n_p):
                a = asd[k, q, i]
                g[i] -= a * vq
                wa = wq * a
                for j in range(n_p):
                    h[i * n_p + j] -= wa * asd[k, q, j]
        for i in range(4, n_p):
            g[i] += shape_weight[i] * c[k, i - 4]
        for col in range(n_p):                       # elimination with partial pivoting
            piv = col
            for i in range(col + 1, n_p):
                if fabs(h[i * n_p + col]) > fabs(h[piv * n_p + col]):
                    piv = i
            if piv != col:
                for j in range(n_p):
                    t = h[col * n_p + j]
                    h[col * n_p + j] = h[piv * n_p + j]
                    h[piv * n_p + j] = t
                t = g[col]
                g[col] = g[piv]
                g[piv] = t
            inv = 1.0 / h[col * n_p + col]
            for i in range(col + 1, n_p):
                f = h[i * n_p + col] * inv
                if f != 0.0:
                    for j in range(col + 1, n_p):
                        h[i * n_p + j] -= f * h[col * n_p + j]
                    g[i] -= f * g[col]
        for i in range(n_p - 1, -1, -1):
            acc = g[i]
            for j in range(i + 1, n_p):
                acc -= h[i * n_p + j] * delta[k, j]
            delta[k, i] = acc / h[i * n_p + i]
    free(h)


def channel_products(const float[:, ::1] gradients, const float[:, ::1] residuals, float[:, ::1] out):
    """The gradient of an appearance instance weighted by the residual.

    ``out[k, 2 p + d]`` = sum over channels ``c`` of
    ``gradients[k, (p C + c) 2 + d] residuals[k, p C + c]``: rows of
    ``(P, C, 2)`` gradients and ``(P, C)`` residuals, flattened, to ``(P, 2)``.

    Parameters
    ----------
    gradients : (K, 2 P C) float32
    residuals : (K, P C) float32
    out : (K, 2 P) float32, output

    All arrays C-contiguous.
    """
    with nogil:
        c_channel_products(gradients, residuals, out)


def row_rms(const real[:, ::1] a, double[::1] out):
    """``out[k]`` = root mean square of row ``a[k]`` of a C-contiguous (K, D) float32 or float64
    array (float64 sums)."""
    with nogil:
        c_row_rms(a, out)


def schur_steps(const double[:, :, ::1] sdtsd, const double[:, :, ::1] asd, const double[::1] weights,
                const double[:, ::1] vector, const double[::1] shape_weight, const double[:, ::1] c,
                const double[:, ::1] sdtr, double[:, ::1] delta):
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

    All arrays C-contiguous.
    """
    with nogil:
        c_schur_steps(sdtsd, asd, weights, vector, shape_weight, c, sdtr, delta)
