# The compiled loops of aam.texture_model, for other compiled loops to cimport.

cdef void c_normalise_rows(const float[:, ::1] textures, float[:, ::1] out) noexcept nogil
