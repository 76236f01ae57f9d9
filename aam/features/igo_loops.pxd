# The compiled loop of aam.features.igo, for other compiled loops to cimport.

cdef void c_gradient_orientations(const float[:, ::1] gray, float[:, :, ::1] out) noexcept nogil
