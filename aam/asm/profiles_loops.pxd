# The compiled loops of aam.asm.profiles, for other compiled loops to cimport.

from libc.math cimport floor

#: The pixel types an image may have: float32 (as aam.validation.as_gray gives it) or float64.
ctypedef fused pixel:
    float
    double

cdef extern from *:
    """
    #define AAM_ASM_TINY 1e-9
    """
    # Below this, a norm or a length counts as zero: aam.asm.profiles.TINY (a test checks they agree).
    const double c_TINY "AAM_ASM_TINY"

cdef void c_row_normals(const double[:, ::1] points, double cos_r, double sin_r, const Py_ssize_t[::1] point,
                        const Py_ssize_t[::1] prev, const Py_ssize_t[::1] nxt, Py_ssize_t n_isolated,
                        double* out) noexcept nogil


cdef inline double c_bilinear_replicated(const pixel[:, ::1] image, double x, double y) noexcept nogil:
    """Bilinear sample of `image` at ``(x, y)``, edges replicated (inline: it runs once a sample)."""
    cdef Py_ssize_t h = image.shape[0], w = image.shape[1]
    cdef double x0 = floor(x), y0 = floor(y)
    cdef double fx = x - x0, fy = y - y0
    cdef Py_ssize_t ix = <Py_ssize_t>x0, iy = <Py_ssize_t>y0
    cdef Py_ssize_t ix0 = min(max(ix, 0), w - 1), ix1 = min(max(ix + 1, 0), w - 1)
    cdef Py_ssize_t iy0 = min(max(iy, 0), h - 1), iy1 = min(max(iy + 1, 0), h - 1)
    cdef double top = (1.0 - fx) * image[iy0, ix0] + fx * image[iy0, ix1]
    cdef double bottom = (1.0 - fx) * image[iy1, ix0] + fx * image[iy1, ix1]
    return (1.0 - fy) * top + fy * bottom
