# The compiled loops of aam.fitting.views, for other compiled loops to cimport.

cdef void c_crop_box(const double[:, :] points, double pad_sizes, double pad_pixels, Py_ssize_t width,
                     Py_ssize_t height, Py_ssize_t* box) noexcept nogil
cdef tuple c_make_view(const float[:, ::1] gray, const double[:, ::1] shape, const double[:, ::1] mean,
                       double ref_scale, double pad_sizes, double pad_pixels, bint igo)
