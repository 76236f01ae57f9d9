# The compiled loops of aam.tracking.motion, for other compiled loops to cimport.

cdef void c_extrapolate(const double[:, ::1] prev, const double[:, ::1] prev2, const double[::1] ones,
                        double damping, double[:, ::1] out) noexcept nogil
