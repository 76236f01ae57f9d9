# The compiled loop of aam.start_regression, for other compiled loops to cimport.

from libc.stdint cimport int64_t

cdef void c_regress_start(const float[:, :, ::1] view, const int64_t[:, ::1] vertices, const double[:, ::1] weights,
                          const float[::1] template, const float[:, :, ::1] stages, const double[:, ::1] basis,
                          const double[::1] mean_flat, const double[:, ::1] scaled_modes,
                          const double[:, ::1] unscaled_modes, double[:, ::1] c, double[:, ::1] pose,
                          double[:, :, ::1] shape, float[:, ::1] raw, double[:, ::1] c_new) noexcept nogil
cdef void c_regress_start_at(const float* flat, Py_ssize_t height, Py_ssize_t width, Py_ssize_t n_ch,
                             const int64_t[:, ::1] vertices, const double[:, ::1] weights,
                             const float[::1] template, const float[:, :, ::1] stages, const double[:, ::1] basis,
                             const double[::1] mean_flat, const double[:, ::1] scaled_modes,
                             const double[:, ::1] unscaled_modes, double[:, ::1] c, double[:, ::1] pose,
                             double[:, :, ::1] shape, float[:, ::1] raw, double[:, ::1] c_new) noexcept nogil
