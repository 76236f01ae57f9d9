# The compiled loops of aam.warp.sampling, for other compiled loops to cimport.

from libc.stdint cimport int64_t

cdef void c_warp_maps(const int64_t[:, ::1] vertices, const double[:, ::1] weights, const double[:, :, ::1] shapes,
                      float[:, ::1] out) noexcept nogil
cdef void c_sample_texture(const float[:, :, ::1] view, const int64_t[:, ::1] vertices,
                           const double[:, ::1] weights, const double[:, ::1] shape, float[::1] out) noexcept nogil
cdef void c_sample_texture_at(const float* flat, Py_ssize_t height, Py_ssize_t width, Py_ssize_t n_ch,
                              const int64_t[:, ::1] vertices, const double[:, ::1] weights,
                              const double[:, ::1] shape, float* out) noexcept nogil
