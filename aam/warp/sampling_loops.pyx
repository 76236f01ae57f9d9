"""The compiled loops of :mod:`aam.warp.sampling`: warped pixel positions, and the texture sampled there.

Each loop is a ``c_`` function (no GIL, for other compiled loops: ``cimport``
it from ``aam.warp.sampling_loops``) and a Python function of the same name
without the prefix, which :mod:`aam.warp.sampling` exports.
"""

from libc.math cimport floor, fma, fmaf
from libc.stdint cimport int64_t


cdef void c_warp_maps(const int64_t[:, ::1] vertices, const double[:, ::1] weights, const double[:, :, ::1] shapes,
                      float[:, ::1] out) noexcept nogil:
    cdef Py_ssize_t n_pix = vertices.shape[0], k, p, base
    cdef int64_t a, b, c
    cdef double wa, wb, wc
    for k in range(shapes.shape[0]):
        base = k * n_pix
        for p in range(n_pix):
            a = vertices[p, 0]
            b = vertices[p, 1]
            c = vertices[p, 2]
            wa = weights[p, 0]
            wb = weights[p, 1]
            wc = weights[p, 2]
            out[base + p, 0] = <float> (wa * shapes[k, a, 0] + wb * shapes[k, b, 0] + wc * shapes[k, c, 0])
            out[base + p, 1] = <float> (wa * shapes[k, a, 1] + wb * shapes[k, b, 1] + wc * shapes[k, c, 1])
    for p in range(shapes.shape[0] * n_pix, out.shape[0]):
        out[p, 0] = -10.0
        out[p, 1] = -10.0


cdef inline void _bilinear(const float* flat, Py_ssize_t height, Py_ssize_t width, Py_ssize_t n_ch,
                           const int64_t[:, ::1] vertices, const double[:, ::1] weights,
                           const double[:, ::1] shape, float* out) noexcept nogil:
    """Bilinear samples of `flat` ((height, width, n_ch)) at the warped pixels, 0 outside."""
    cdef size_t step = <size_t> n_ch, row = <size_t> width * step, i, j, o, ch
    cdef Py_ssize_t p, a, b, c, sx, sy, sx0, sy0, xx, yy, dx, dy
    cdef double wa, wb, wc, x, y, fx0, fy0
    cdef float fx, fy, w00, w01, w10, w11, v, one = 1.0
    for p in range(vertices.shape[0]):
        a = vertices[p, 0]
        b = vertices[p, 1]
        c = vertices[p, 2]
        wa = weights[p, 0]
        wb = weights[p, 1]
        wc = weights[p, 2]
        x = fma(wc, shape[c, 0], fma(wb, shape[b, 0], wa * shape[a, 0]))
        y = fma(wc, shape[c, 1], fma(wb, shape[b, 1], wa * shape[a, 1]))
        o = <size_t> p * step
        if 0.0 <= x < width - 1 and 0.0 <= y < height - 1:          # the 2 x 2 neighbours inside
            sx = <int> x
            sy = <int> y
            fx = <float> (x - sx)
            fy = <float> (y - sy)
            w00 = (one - fy) * (one - fx)
            w01 = (one - fy) * fx
            w10 = fy * (one - fx)
            w11 = fy * fx
            i = <size_t> sy * row + <size_t> sx * step
            j = i + row
            for ch in range(step):
                out[o + ch] = fmaf(w11, flat[j + step + ch],
                                   fmaf(w10, flat[j + ch], fmaf(w01, flat[i + step + ch], w00 * flat[i + ch])))
        elif -1.0 < x < width and -1.0 < y < height:                # on the edge: outside counts as 0
            fx0 = floor(x)
            fy0 = floor(y)
            sx0 = <Py_ssize_t> fx0
            sy0 = <Py_ssize_t> fy0
            fx = <float> (x - fx0)
            fy = <float> (y - fy0)
            for ch in range(step):
                v = 0.0
                for dy in range(2):
                    for dx in range(2):
                        xx = sx0 + dx
                        yy = sy0 + dy
                        if 0 <= xx < width and 0 <= yy < height:
                            v += (flat[(<size_t> yy * row + <size_t> xx * step) + ch] * (fx if dx else one - fx)
                                  * (fy if dy else one - fy))
                out[o + ch] = v
        else:                                                       # outside, or NaN
            for ch in range(step):
                out[o + ch] = 0.0


cdef void c_sample_texture(const float[:, :, ::1] view, const int64_t[:, ::1] vertices,
                           const double[:, ::1] weights, const double[:, ::1] shape, float[::1] out) noexcept nogil:
    c_sample_texture_at(&view[0, 0, 0], view.shape[0], view.shape[1], view.shape[2], vertices, weights, shape,
                        &out[0])


cdef void c_sample_texture_at(const float* flat, Py_ssize_t height, Py_ssize_t width, Py_ssize_t n_ch,
                              const int64_t[:, ::1] vertices, const double[:, ::1] weights,
                              const double[:, ::1] shape, float* out) noexcept nogil:
    if n_ch == 2:                 # compiled apart for one and two channels (constant inner loops)
        _bilinear(flat, height, width, 2, vertices, weights, shape, out)
    elif n_ch == 1:
        _bilinear(flat, height, width, 1, vertices, weights, shape, out)
    else:
        _bilinear(flat, height, width, n_ch, vertices, weights, shape, out)


def warp_maps(const int64_t[:, ::1] vertices, const double[:, ::1] weights, const double[:, :, ::1] shapes,
              float[:, ::1] out):
    """Image positions of the frame's pixels for each of K shapes, as remap maps.

    Parameters
    ----------
    vertices : (P, 3) int64
    weights : (P, 3) float64
    shapes : (K, N, 2) float64
    out : (M, 2) float32, M >= K P, output
        Rows ``k P .. (k+1) P - 1`` get shape ``k``'s positions; the rest is
        set to -10 (outside any image: samples there are the border value).

    All arrays C-contiguous.
    """
    with nogil:
        c_warp_maps(vertices, weights, shapes, out)


def sample_texture(const float[:, :, ::1] view, const int64_t[:, ::1] vertices, const double[:, ::1] weights,
                   const double[:, ::1] shape, float[::1] out):
    """The texture of one shape, bilinear with border 0: :func:`warp_maps` and ``cv2.remap`` in one pass.

    Interpolation is exact at the warped positions (OpenCV's remap rounds
    them to 1/32 pixel for some channel counts, so the two differ by up to
    that). The loop over pixels is compiled apart for one and two channels.

    Parameters
    ----------
    view : (H, W, C) float32, C-contiguous
    vertices, weights : (P, 3) int64, float64
    shape : (N, 2) float64
    out : (P C,) float32, output
    """
    with nogil:
        c_sample_texture(view, vertices, weights, shape, out)
