# The compiled loops of aam.features.resize, for other compiled loops to cimport.

cdef void c_area_resize(const float[:, ::1] src, float[:, ::1] out) noexcept nogil
cdef tuple c_downscale_rows(const float[:, ::1] rows, Py_ssize_t x0, Py_ssize_t width, double factor)
cdef void c_block_average_float(const float[:, ::1] rows, Py_ssize_t x0, Py_ssize_t k, double scale,
                                float[:, ::1] out) noexcept nogil
