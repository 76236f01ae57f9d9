"""The compiled loop of :mod:`aam.texture_model`: the fits' photometric normalisation.

A ``c_`` function (no GIL, for other compiled loops: ``cimport`` it from
``aam.texture_model_loops``) and a Python function of the same name without
the prefix, which :mod:`aam.texture_model` exports.
"""

from libc.math cimport sqrt


cdef void c_normalise_rows(const float[:, ::1] textures, float[:, ::1] out) noexcept nogil:
    cdef Py_ssize_t n_rows = textures.shape[0], dim = textures.shape[1], k, i
    cdef double total, mu, sq, d, sd, inv
    for k in range(n_rows):
        total = 0.0
        for i in range(dim):
            total += textures[k, i]
        mu = total / dim
        sq = 0.0
        for i in range(dim):
            d = textures[k, i] - mu
            sq += d * d
        sd = sqrt(sq / dim)
        inv = 1.0 / sd if sd > 1e-12 else 1.0
        for i in range(dim):
            out[k, i] = <float> ((textures[k, i] - mu) * inv)


def normalise_rows(const float[:, ::1] textures, float[:, ::1] out):
    """Each row of `textures` (K, D) to zero mean and unit standard deviation, into `out`.

    Both float32, C-contiguous. A constant row (standard deviation <= 1e-12)
    is only centred. `out` may be `textures` itself.
    """
    with nogil:
        c_normalise_rows(textures, out)
