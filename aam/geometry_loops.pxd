# The compiled loops of aam.geometry, for other compiled loops to cimport.

cdef double c_fitted_scale(const double[:, :] source, const double[:, :] target) noexcept nogil
cdef void c_fit_weighted_similarity(const double[:, :] source, const double[:, :] target,
                                    const double[:] weights, double* pose) noexcept nogil
