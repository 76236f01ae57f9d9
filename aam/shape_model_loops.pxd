# The compiled loops of aam.shape_model, for other compiled loops to cimport.

cdef void c_project_shapes(const double[:, :, ::1] shapes, const double[:, ::1] c0, const double[::1] mean_flat,
                           const double[:, ::1] scaled_modes, const double[:, ::1] unscaled_modes,
                           Py_ssize_t n_iter, double[:, ::1] c_out, double[:, ::1] pose_out) noexcept nogil
cdef void c_shapes_of(const double[:, ::1] c, const double[:, ::1] pose, const double[::1] mean_flat,
                      const double[:, ::1] scaled_modes, double[:, :, ::1] out) noexcept nogil
