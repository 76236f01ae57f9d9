"""The compiled loop of :mod:`aam.features.igo`: image gradient orientations.

A ``c_`` function (no GIL, for other compiled loops: ``cimport`` it from
``aam.features.igo_loops``) and a Python function of the same name without
the prefix, which :mod:`aam.features.igo` exports.
"""

from libc.math cimport sqrtf
from libc.stdlib cimport free, malloc


cdef inline void _orientation(float gx, float gy, float* o) noexcept nogil:
    """``(gx, gy)`` divided by its magnitude into ``o[0], o[1]``; 0 below a magnitude of 1e-3."""
    cdef float tiny = 1e-3
    cdef float square = gx * gx + gy * gy
    cdef float inv = <float> 1.0 / sqrtf(square) if square >= tiny * tiny else <float> 0.0
    o[0] = gx * inv
    o[1] = gy * inv


cdef void c_gradient_orientations(const float[:, ::1] gray, float[:, :, ::1] out) noexcept nogil:
    cdef Py_ssize_t height = gray.shape[0], width = gray.shape[1], x, y, ya, yb, xa, xb, e
    cdef float two = 2.0
    cdef const float* up
    cdef const float* mid
    cdef const float* down
    cdef float* row
    cdef float* smooth = <float*> malloc(2 * width * sizeof(float))   # up + 2 mid + down, per column
    cdef float* diff = smooth + width                                  # down - up, per column
    if smooth == NULL:
        return
    for y in range(height):
        ya = y - 1 if y > 0 else 1
        yb = y + 1 if y < height - 1 else height - 2
        up = &gray[ya, 0]
        mid = &gray[y, 0]
        down = &gray[yb, 0]
        for x in range(width):
            smooth[x] = up[x] + two * mid[x] + down[x]
            diff[x] = down[x] - up[x]
        row = &out[y, 0, 0]
        for x in range(1, width - 1):                  # the interior, without branches (vectorised)
            _orientation(smooth[x + 1] - smooth[x - 1], diff[x - 1] + two * diff[x] + diff[x + 1], row + 2 * x)
        for e in range(2):                             # the first and last column, reflected
            x = 0 if e == 0 else width - 1
            xa = x - 1 if x > 0 else 1
            xb = x + 1 if x < width - 1 else width - 2
            _orientation(smooth[xb] - smooth[xa], diff[xa] + two * diff[x] + diff[xb], row + 2 * x)
    free(smooth)


def gradient_orientations(const float[:, ::1] gray, float[:, :, ::1] out):
    """Image gradient orientations: ``(cos, sin)`` of the 3x3 Sobel gradient.

    The gradient of ``cv2.Sobel(gray, cv2.CV_32F, 1, 0)`` / ``(0, 1)``
    (``ksize=3``, border reflected as ``BORDER_REFLECT_101``), divided by its
    magnitude; ``(0, 0)`` where the magnitude is below 1e-3. Each row is
    first combined vertically (the smoothing ``[1, 2, 1]`` and the
    difference ``[-1, 0, 1]`` down the columns), then horizontally, so both
    passes vectorise.

    Parameters
    ----------
    gray : (H, W) float32, C-contiguous, H, W >= 2
    out : (H, W, 2) float32, C-contiguous, output
    """
    with nogil:
        c_gradient_orientations(gray, out)
