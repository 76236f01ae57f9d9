"""The compiled loop of :mod:`aam.texture_model`: the fits' photometric normalisation.

A ``c_`` function (no GIL, for other compiled loops: ``cimport`` it from
``aam.texture_model_loops``) and a Python function of the same name without
the prefix, which :mod:`aam.texture_model` exports.
"""

from libc.math cimport sqrt


DEF LANES = 16      # partial sums: independent chains, so a float64 sum of float32 runs at full width


cdef void c_normalise_rows(const float[:, ::1] textures, float[:, ::1] out) noexcept nogil:
    cdef Py_ssize_t n_rows = textures.shape[0], dim = textures.shape[1], k, i, j, n_full = dim - dim % LANES
    cdef double total, mu, sq, d, sd, inv
    cdef double part[LANES]
    cdef const float* t
    for k in range(n_rows):
        t = &textures[k, 0]
        for j in range(LANES):
            part[j] = 0.0
        for i in range(0, n_full, LANES):
            for j in range(LANES):
                part[j] += t[i + j]
        total = 0.0
        for j in range(LANES):
            total += part[j]
        for i in range(n_full, dim):
            total += t[i]
        mu = total / dim
        for j in range(LANES):
            part[j] = 0.0
        for i in range(0, n_full, LANES):
            for j in range(LANES):
                d = t[i + j] - mu
                part[j] += d * d
        sq = 0.0
        for j in range(LANES):
            sq += part[j]
        for i in range(n_full, dim):
            d = t[i] - mu
            sq += d * d
        sd = sqrt(sq / dim)
        inv = 1.0 / sd if sd > 1e-12 else 1.0
        for i in range(dim):
            out[k, i] = <float> ((t[i] - mu) * inv)


def normalise_rows(const float[:, ::1] textures, float[:, ::1] out):
    """Each row of `textures` (K, D) to zero mean and unit standard deviation, into `out`.

    Both float32, C-contiguous. A constant row (standard deviation <= 1e-12)
    is only centred. `out` may be `textures` itself.
    """
    with nogil:
        c_normalise_rows(textures, out)
