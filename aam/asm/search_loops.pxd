# The compiled loops of aam.asm.search, for other compiled loops to cimport (the searches themselves,
# c_search and c_search_level, take either pixel type and stay inside their module).

cdef void c_model_points(const double[:, ::1] mean, const double[:, ::1] modes, const double[::1] sigmas,
                         const double[::1] c, double[:, ::1] out) noexcept nogil
cdef void c_fit_shape(const double[:, ::1] target, const double[::1] w, const double[::1] c_start,
                      const double[:, ::1] mean, const double[:, ::1] modes, const double[::1] sigmas,
                      const double[::1] shrink, double bound, Py_ssize_t n_alt, double[::1] c, double* pose,
                      double[:, ::1] points, double* local) noexcept nogil
