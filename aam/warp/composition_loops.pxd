# The compiled loop of aam.warp.composition, for other compiled loops to cimport.

from libc.stdint cimport int64_t

cdef void c_compose_warps(const double[:, :, ::1] shapes, const double[:, ::1] delta, const double[:, ::1] basis,
                          const int64_t[::1] affine_ptr, const int64_t[::1] affine_rows,
                          const double[::1] affine_values, double[:, :, ::1] out) noexcept nogil
