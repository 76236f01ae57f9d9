"""The piecewise-affine warp between a reference frame and shapes in images.

The reference frame is the mean shape drawn at a chosen resolution. Every
pixel of its mask lies in one triangle of the mean's triangulation with fixed
barycentric weights, so the image position of that pixel under any target
shape is a fixed sparse linear map of the shape's vertices::

    x_image(pixel) = sum_j  beta[pixel, j] * shape[j]

That map, the triangle of each pixel and the neighbours used for gradients
are precomputed once; sampling an image is one compiled pass that computes
the positions (:func:`aam.warp.sampling.warp_maps`) and one ``cv2.remap``.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import ArrayLike

from ..errors import ImageError, ParameterError, ParameterTypeError, ShapeError
from ..limits import MAX_FRAME_PIXELS
from ..validation import as_count, as_image_size, as_list, as_number, as_points, as_positive, check_image
from .delaunay import triangle_areas, triangulate
from .sampling import warp_maps

__all__ = ["PiecewiseAffineWarp", "check_triangles", "check_frame_size", "INTERPOLATIONS"]

#: The ``cv2.remap`` interpolations :meth:`PiecewiseAffineWarp.sample` and ``render`` take.
INTERPOLATIONS = (cv2.INTER_NEAREST, cv2.INTER_LINEAR, cv2.INTER_CUBIC, cv2.INTER_LANCZOS4)

_REMAP_WIDTH = 1024  # samples are laid out as rows of this width for cv2.remap
_RASTER_CHUNK = 1 << 21  # candidate (triangle, pixel) pairs rasterised at a time


def check_triangles(triangles: ArrayLike, n_points: int, name: str = "triangles") -> np.ndarray:
    """`triangles` as an int32 ``(T, 3)`` array of vertex indices in ``[0, n_points)``, or an error naming `name`.

    Raises
    ------
    ParameterTypeError
        For anything but integers (floats of integer value pass).
    ShapeError
        For another shape, no triangle, more than 65534 of them, or an index out of range.
    """
    try:
        tris = np.asarray(triangles)
    except (TypeError, ValueError):
        tris = np.asarray(None)
    integral = np.issubdtype(tris.dtype, np.integer) or (
        np.issubdtype(tris.dtype, np.floating) and np.all(np.isfinite(tris)) and np.all(tris == np.round(tris)))
    if tris.dtype == np.bool_ or not integral:
        raise ParameterTypeError(f"{name}: expected a (T, 3) array of vertex indices, got {triangles!r:.80}")
    if tris.ndim != 2 or tris.shape[1] != 3 or tris.size == 0:
        raise ShapeError(f"{name}: expected a (T, 3) integer array, got shape {tris.shape}")
    if len(tris) >= 65535:
        raise ShapeError(f"{name}: at most 65534 supported, got {len(tris)}")
    if tris.min() < 0 or tris.max() >= n_points:
        bad = tris[(tris < 0) | (tris >= n_points)][0]
        raise ShapeError(f"{name}: vertex indices must lie in [0, {n_points}), got {int(bad)}")
    return tris.astype(np.int32)


def check_frame_size(width: int, height: int, name: str = "frame_size") -> tuple[int, int]:
    """``(width, height)`` of a reference frame: positive integers, at most
    :data:`~aam.limits.MAX_FRAME_PIXELS` pixels in all (checked before a frame is rasterised).

    Raises
    ------
    ParameterTypeError, ParameterError
        Naming `name` (and the limit).
    """
    width, height = as_count(width, name, minimum=1), as_count(height, name, minimum=1)
    if width * height > MAX_FRAME_PIXELS:
        raise ParameterError(f"{name}: a {width} x {height} frame is more than {MAX_FRAME_PIXELS} pixels "
                             f"(aam.limits.MAX_FRAME_PIXELS)")
    return width, height


def _check_interpolation(interpolation):
    if isinstance(interpolation, (bool, np.bool_)) or interpolation not in INTERPOLATIONS:
        raise ParameterError(f"interpolation: expected one of cv2.INTER_NEAREST, INTER_LINEAR, INTER_CUBIC, "
                             f"INTER_LANCZOS4, got {interpolation!r}")


def _affines(src, dst):
    """Per-triangle 2x3 affine maps taking triangles `src` (T,3,2) onto `dst`."""
    ones = np.ones(src.shape[:2] + (1,))
    a = np.concatenate([src, ones], axis=2)              # (T, 3, 3)
    return np.linalg.solve(a, dst).transpose(0, 2, 1)    # (T, 2, 3)


class PiecewiseAffineWarp:
    """Piecewise-affine warp from a reference frame onto any shape.

    Parameters
    ----------
    reference_shape : (N, 2) array_like
        The shape in reference-frame pixel coordinates.
    triangles : (T, 3) array_like of int, optional
        Triangulation of the points; Delaunay of `reference_shape` if omitted.
    frame_size : (width, height), optional
        Size of the frame; by default the shape's extent plus a margin of 2.

    Attributes
    ----------
    mask : (H, W) bool ndarray
        Frame pixels covered by the triangulation.
    pixels : (P, 2) ndarray
        ``(x, y)`` of the mask pixels, in row-major order; textures are
        vectors over these pixels.
    pixel_triangle : (P,) ndarray
        Triangle index of each mask pixel.
    barycentric : (P, 3) float64 ndarray
        Weights of the triangle's vertices at each mask pixel.
    pixel_vertices : (P, 3) int64 ndarray
        The vertices of each mask pixel's triangle (what :attr:`barycentric`
        weighs): pixel ``p`` lands at ``barycentric[p] @ shape[pixel_vertices[p]]``.

    Examples
    --------
    >>> mean = np.array([[10, 10], [50, 12], [30, 45], [12, 40]], float)
    >>> warp = PiecewiseAffineWarp(mean)
    >>> image = np.random.default_rng(0).uniform(0, 255, (100, 100)).astype(np.float32)
    >>> texture = warp.sample(image, mean + 20)          # shape shifted by 20 px
    >>> texture.shape == (warp.n_pixels,)
    True
    """

    def __init__(self, reference_shape: ArrayLike, triangles: ArrayLike | None = None,
                 frame_size: tuple[int, int] | None = None):
        ref = as_points(reference_shape, name="reference_shape")
        tris = triangulate(ref) if triangles is None else check_triangles(triangles, len(ref))
        if frame_size is None:
            frame_size = (np.ceil(ref[:, 0].max()) + 3, np.ceil(ref[:, 1].max()) + 3)
        elif len(as_list(frame_size, "frame_size")) != 2:
            raise ParameterTypeError(f"frame_size: expected (width, height), got {frame_size!r}")
        width, height = check_frame_size(*frame_size)
        self.reference_shape = ref
        self.triangles = tris
        self.frame_size = (width, height)
        self._rasterise()
        self._precompute_gradient_stencil()

    @classmethod
    def from_shape(cls, shape: ArrayLike, *, n_pixels: float | None = None, scale: float = 1.0,
                   triangles: ArrayLike | None = None, margin: int = 2) -> PiecewiseAffineWarp:
        """Place `shape` in a fresh frame, scaled to about `n_pixels` mask pixels.

        Parameters
        ----------
        shape : (N, 2) array_like
            Any shape (for instance a normalised mean); only its form matters.
        n_pixels : int, optional
            Target number of pixels in the mask; otherwise `shape` is scaled
            by `scale`.
        triangles : (T, 3) array_like, optional
        margin : int
            Empty pixels kept around the shape.
        """
        shape = as_points(shape, name="shape")
        tris = triangulate(shape) if triangles is None else check_triangles(triangles, len(shape))
        margin = as_count(margin, "margin")
        if n_pixels is not None:
            n_pixels = as_positive(n_pixels, "n_pixels", MAX_FRAME_PIXELS, "aam.limits.MAX_FRAME_PIXELS")
            area = np.abs(triangle_areas(shape[tris])).sum()
            if not area > 0:
                raise ShapeError("shape: triangulation has zero area")
            scale = np.sqrt(n_pixels / area)
        else:
            scale = as_positive(scale, "scale")
        ref = (shape - shape.min(axis=0)) * scale + margin
        extent = np.ceil(ref.max(axis=0)) + margin + 1
        if not np.prod(extent) <= MAX_FRAME_PIXELS:        # before a frame of it is made
            raise ParameterError(f"n_pixels, scale: a frame of {extent[0]:.0f} x {extent[1]:.0f} pixels is more "
                                 f"than {MAX_FRAME_PIXELS} (aam.limits.MAX_FRAME_PIXELS)")
        return cls(ref, tris, (int(extent[0]), int(extent[1])))

    # -- precomputation ---------------------------------------------------
    def _rasterise(self):
        width, height = self.frame_size
        ref, tris = self.reference_shape, self.triangles
        owner = np.full(height * width, -1, dtype=np.int64)
        bary = np.zeros((height * width, 3))
        corners = ref[tris]                                   # (T, 3, 2)
        lo = np.maximum(np.floor(corners.min(axis=1)).astype(np.int64), 0)
        hi = np.minimum(np.ceil(corners.max(axis=1)).astype(np.int64), [width - 1, height - 1])
        edges = np.stack([corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]], axis=2)  # (T, 2, 2)
        det = edges[:, 0, 0] * edges[:, 1, 1] - edges[:, 0, 1] * edges[:, 1, 0]
        # a degenerate triangle, or one whose box is off the frame, covers nothing
        live = np.flatnonzero((np.abs(det) >= 1e-12) & np.all(hi >= lo, axis=1))
        inverse = np.zeros_like(edges)
        inverse[live] = np.linalg.inv(edges[live])
        # every triangle's box pixels at once, in triangle order, a bounded number of candidates at a time
        counts = np.prod(hi[live] - lo[live] + 1, axis=1)
        for chunk in np.split(live, np.flatnonzero(np.diff(np.cumsum(counts) // _RASTER_CHUNK)) + 1):
            n = np.prod(hi[chunk] - lo[chunk] + 1, axis=1)
            t = np.repeat(chunk, n)
            k = np.arange(len(t)) - np.repeat(np.cumsum(n) - n, n)       # index within its triangle's box
            box_w = (hi[t, 0] - lo[t, 0] + 1)
            xs, ys = lo[t, 0] + k % box_w, lo[t, 1] + k // box_w
            dx, dy = xs - corners[t, 0, 0], ys - corners[t, 0, 1]
            inv = inverse[t]
            d1 = dx * inv[:, 0, 0] + dy * inv[:, 0, 1]
            d2 = dx * inv[:, 1, 0] + dy * inv[:, 1, 1]
            b = np.stack([1 - (d1 + d2), d1, d2], axis=1)
            inside = np.flatnonzero((b >= -1e-9).all(axis=1))
            pixel = ys[inside] * width + xs[inside]
            # the first triangle (in order) that holds a pixel owns it
            pixel, first = np.unique(pixel, return_index=True)
            free = owner[pixel] < 0
            owner[pixel[free]] = t[inside[first[free]]]
            bary[pixel[free]] = b[inside[first[free]]]
        owner = owner.reshape(height, width)
        bary = bary.reshape(height, width, 3)
        self.mask = owner >= 0
        if not self.mask.any():
            raise ShapeError("reference_shape: the triangulation covers no pixel of the frame")
        ys, xs = np.nonzero(self.mask)
        self.pixels = np.stack([xs, ys], axis=1).astype(np.float64)
        self.pixel_triangle = owner[ys, xs]
        self.barycentric = np.ascontiguousarray(bary[ys, xs], dtype=np.float64)
        # each pixel's three corners, weighted by `barycentric` (for the compiled sampler too)
        self.pixel_vertices = np.ascontiguousarray(tris[self.pixel_triangle], dtype=np.int64)

    def _precompute_gradient_stencil(self):
        """Neighbour indices for the gradient: central differences inside the
        mask, one-sided ones where a neighbour falls outside it."""
        index = np.full(self.mask.shape, -1, dtype=np.int64)
        index[self.mask] = np.arange(self.n_pixels)
        padded = np.pad(index, 1, constant_values=-1)
        x = self.pixels[:, 0].astype(int) + 1
        y = self.pixels[:, 1].astype(int) + 1
        me = np.arange(self.n_pixels)
        stencil, steps = [], []
        for fwd, bwd in ((padded[y, x + 1], padded[y, x - 1]), (padded[y + 1, x], padded[y - 1, x])):
            f = np.where(fwd >= 0, fwd, me)
            b = np.where(bwd >= 0, bwd, me)
            stencil += [f, b]
            steps.append((fwd >= 0).astype(float) + (bwd >= 0))
        self._stencil = np.stack(stencil, axis=1)
        with np.errstate(divide="ignore"):
            self._inv_steps = np.where(np.stack(steps, axis=1) > 0, 1.0 / np.stack(steps, axis=1), 0.0)
        self._index = index
        self._nearest = None

    def _nearest_pixel(self) -> np.ndarray:
        """The nearest mask pixel of every frame pixel, to extend textures past the mask (computed
        on first use: scipy.ndimage, whose import costs 0.1-0.2 s, is needed by rendering only)."""
        if self._nearest is None:
            import scipy.ndimage
            _, (iy, ix) = scipy.ndimage.distance_transform_edt(~self.mask, return_indices=True)
            self._nearest = self._index[iy, ix]
        return self._nearest

    def _barycentric_combination(self, values: np.ndarray) -> np.ndarray:
        """Each mask pixel's barycentric combination of its corners' rows of `values` ``(N, ...)``."""
        corners = values[self.pixel_vertices]                                   # (P, 3, ...)
        w = self.barycentric.reshape(self.barycentric.shape + (1,) * (values.ndim - 1))
        return w[:, 0] * corners[:, 0] + w[:, 1] * corners[:, 1] + w[:, 2] * corners[:, 2]

    # -- properties -------------------------------------------------------
    @property
    def n_pixels(self) -> int:
        """Number of pixels in the mask (the length of a texture)."""
        return len(self.pixels)

    @property
    def n_points(self) -> int:
        """Number of vertices (landmarks) of the reference shape."""
        return len(self.reference_shape)

    # -- warping ----------------------------------------------------------
    def _check_texture(self, texture, dtype):
        try:
            texture = np.asarray(texture) if dtype is np.asarray else np.asarray(texture, dtype=dtype)
        except (TypeError, ValueError):
            raise ShapeError("texture: not a numeric array") from None
        if texture.ndim not in (1, 2) or texture.shape[0] != self.n_pixels:
            raise ShapeError(f"texture: expected ({self.n_pixels},) or ({self.n_pixels}, C) values, got shape "
                             f"{texture.shape}")
        return texture

    def _check_shape(self, shape):
        try:
            shape = np.asarray(shape, dtype=np.float64)
        except (TypeError, ValueError):
            raise ShapeError(f"shape: expected ({self.n_points}, 2) points") from None
        if shape.shape != (self.n_points, 2):
            raise ShapeError(f"shape: expected ({self.n_points}, 2) points, got {shape.shape}")
        if not np.isfinite(shape).all():
            raise ShapeError("shape: contains NaN or inf")
        return shape

    def image_coordinates(self, shape: ArrayLike) -> np.ndarray:
        """``(P, 2)`` image positions of the mask pixels when warped onto `shape`."""
        return self._barycentric_combination(self._check_shape(shape))

    def sample(self, image: np.ndarray, shape: ArrayLike, *, interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
        """Sample `image` at `shape`: the shape-free texture in the reference frame.

        Parameters
        ----------
        image : (H, W) or (H, W, C) ndarray
            float32 or uint8; use :func:`aam.validation.as_gray` to convert.
        shape : (N, 2) or (K, N, 2) array_like
            Where the reference shape lies in `image`; K shapes are sampled
            in one ``cv2.remap``.

        Returns
        -------
        texture : (P,) / (P, C), or (K, P) / (K, P, C) float32 ndarray
            Samples at the mask pixels; 0 where they fall outside the image.
        """
        check_image(image)
        if image.ndim == 3 and image.shape[2] > 4:
            raise ImageError(f"image: at most 4 channels, got {image.shape[2]}")
        _check_interpolation(interpolation)
        try:
            shape = np.asarray(shape, dtype=np.float64)
        except (TypeError, ValueError):
            raise ShapeError(f"shape: expected ({self.n_points}, 2) points") from None
        single = shape.ndim == 2
        shapes = shape[None] if single else shape
        if shapes.ndim != 3 or shapes.shape[1:] != (self.n_points, 2):
            raise ShapeError(f"shape: expected ({self.n_points}, 2) points, got {shape.shape}")
        out = self.sample_shapes(image, np.ascontiguousarray(shapes), interpolation=interpolation)
        return out[0] if single else out

    def sample_shapes(self, image: np.ndarray, shapes: np.ndarray, *, interpolation: int = cv2.INTER_LINEAR
                      ) -> np.ndarray:
        """:meth:`sample` without its checks, for the fitting loops: `image` an image
        :func:`~aam.validation.check_image` passes, of at most 4 channels, and `shapes` a
        float64 ``(K, N, 2)`` array; returns ``(K, P)`` / ``(K, P, C)``.

        Raises
        ------
        ShapeError
            When a shape holds NaN or an infinity.
        """
        if not np.isfinite(shapes).all():
            raise ShapeError("shape: contains NaN or inf")
        k, n = len(shapes), self.n_pixels
        total = k * n
        rows = -(-total // _REMAP_WIDTH)
        maps = np.empty((rows * _REMAP_WIDTH, 2), dtype=np.float32)
        warp_maps(self.pixel_vertices, self.barycentric, np.ascontiguousarray(shapes), maps)
        try:
            out = cv2.remap(image, maps.reshape(rows, _REMAP_WIDTH, 2), None, interpolation,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        except cv2.error as exc:
            raise ImageError(f"image: cannot be sampled (dtype {image.dtype}, shape {image.shape}): "
                             f"{str(exc).strip().splitlines()[-1]}") from None
        out = out.reshape((rows * _REMAP_WIDTH,) + image.shape[2:])[:total]
        return out.reshape((k, n) + image.shape[2:]).astype(np.float32, copy=False)

    def to_frame(self, texture: ArrayLike, fill: float = 0.0) -> np.ndarray:
        """Lay a texture ``(P,)`` / ``(P, C)`` out as an image of the frame (`fill` outside the
        face; NaN leaves it blank in a plot)."""
        texture = self._check_texture(texture, np.asarray)
        if not (isinstance(fill, (float, np.floating)) and np.isnan(fill)):
            fill = as_number(fill, "fill", infinite=True)
        width, height = self.frame_size
        frame = np.full((height, width) + texture.shape[1:], fill, dtype=texture.dtype)
        frame[self.mask] = texture
        return frame

    def from_frame(self, frame: ArrayLike) -> np.ndarray:
        """The texture vector of a frame-sized image (its mask pixels)."""
        frame = np.asarray(frame)
        if frame.shape[:2] != self.mask.shape:
            raise ShapeError(f"frame: expected size {self.mask.shape}, got {frame.shape[:2]}")
        return frame[self.mask]

    def gradient(self, texture: ArrayLike) -> np.ndarray:
        """Gradient of a texture over the frame.

        Central differences inside the mask, one-sided differences at its
        edge (so values outside the mask never leak in).

        Returns
        -------
        (P, 2) or (P, C, 2) ndarray
            ``d/dx`` and ``d/dy`` at each mask pixel.
        """
        texture = self._check_texture(texture, np.float64)
        s, inv = self._stencil, self._inv_steps
        extra = (slice(None),) + (None,) * (texture.ndim - 1)
        gx = (texture[s[:, 0]] - texture[s[:, 1]]) * inv[:, 0][extra]
        gy = (texture[s[:, 2]] - texture[s[:, 3]]) * inv[:, 1][extra]
        return np.stack([gx, gy], axis=-1)

    def jacobian(self, basis: ArrayLike) -> np.ndarray:
        """Derivative of the warped pixel positions with respect to shape vectors.

        Parameters
        ----------
        basis : (K, N, 2) or (K, 2N) array_like
            Directions of motion of the shape's vertices.

        Returns
        -------
        (P, 2, K) ndarray
            ``d x_image / d p_k`` at each mask pixel (the barycentric weights
            of the moved vertices).
        """
        try:
            basis = np.asarray(basis, dtype=np.float64)
        except (TypeError, ValueError):
            raise ShapeError("basis: not a numeric array") from None
        if basis.ndim not in (2, 3) or basis[0].size != 2 * self.n_points:
            raise ShapeError(f"basis: expected (K, {self.n_points}, 2) or (K, {2 * self.n_points}), got {basis.shape}")
        basis = basis.reshape(-1, self.n_points, 2)
        return self._barycentric_combination(basis.transpose(1, 2, 0))         # (N, 2, K) -> (P, 2, K)

    def render(self, texture: ArrayLike, shape: ArrayLike, *, image: np.ndarray | None = None,
               image_size: tuple[int, int] | None = None,
               interpolation: int = cv2.INTER_LINEAR) -> tuple[np.ndarray, np.ndarray]:
        """Paint a reference-frame texture onto `shape` in an image.

        Parameters
        ----------
        texture : (P,) or (P, C) array_like
        shape : (N, 2) array_like
            Where to draw, in image coordinates.
        image : ndarray, optional
            Image to paint into (a copy is returned); a black float32 image of
            `image_size` ``(width, height)`` otherwise.

        Returns
        -------
        image : ndarray
            The painted image.
        mask : (H, W) bool ndarray
            Pixels that were painted.
        """
        shape = self._check_shape(shape)
        texture = self._check_texture(texture, np.float32)
        _check_interpolation(interpolation)
        if image is None:
            if image_size is None:
                image_size = (np.ceil(max(shape[:, 0].max(), 0.0)) + 2, np.ceil(max(shape[:, 1].max(), 0.0)) + 2)
            width, height = as_image_size(image_size)
            image = np.zeros((height, width) + texture.shape[1:], np.float32)
        else:
            check_image(image)
            image = np.array(image, copy=True)
        height, width = image.shape[:2]
        painted = np.zeros((height, width), dtype=bool)
        x0, y0 = np.floor(shape.min(axis=0)).astype(int) - 1
        x1, y1 = np.ceil(shape.max(axis=0)).astype(int) + 1
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width - 1), min(y1, height - 1)
        if x1 < x0 or y1 < y0:
            return image, painted
        # Triangle of every pixel of the target's bounding box (+1 so 0 is "none").
        labels = np.zeros((y1 - y0 + 1, x1 - x0 + 1), dtype=np.uint16)
        shift = 8
        corners = np.round((shape[self.triangles] - [x0, y0]) * (1 << shift)).astype(np.int32)
        areas = triangle_areas(shape[self.triangles])
        for t in np.argsort(-np.abs(areas)):
            if abs(areas[t]) > 1e-9:
                cv2.fillConvexPoly(labels, corners[t], int(t) + 1, lineType=cv2.LINE_8, shift=shift)
        # A one-pixel apron, continuing the nearest triangle's map, so that
        # bilinear sampling at the shape's edge finds texture, not background.
        apron = cv2.dilate(labels, np.ones((3, 3), np.uint8))
        labels = np.where(labels > 0, labels, apron)
        inside = labels > 0
        if not inside.any():
            return image, painted
        ys, xs = np.nonzero(inside)
        tri = labels[ys, xs] - 1
        inv = np.zeros((len(areas), 2, 3))              # image -> frame, of the triangles drawn (a closed
        drawn = np.abs(areas) > 1e-9                     # mouth's collapsed ones have no inverse)
        inv[drawn] = _affines(shape[self.triangles][drawn], self.reference_shape[self.triangles][drawn])
        px, py = xs + x0, ys + y0
        a = inv[tri]
        fx = a[:, 0, 0] * px + a[:, 0, 1] * py + a[:, 0, 2]
        fy = a[:, 1, 0] * px + a[:, 1, 1] * py + a[:, 1, 2]
        # A frame image whose outside repeats the nearest texture value, so
        # bilinear sampling at the edge does not blend in the fill colour.
        frame = self._extended_frame(texture)
        n = len(fx)
        rows = -(-n // _REMAP_WIDTH)
        maps = np.full((rows * _REMAP_WIDTH, 2), -10, np.float32)
        maps[:n, 0], maps[:n, 1] = fx, fy
        values = cv2.remap(frame, maps.reshape(rows, _REMAP_WIDTH, 2), None, interpolation,
                           borderMode=cv2.BORDER_REPLICATE)
        values = values.reshape((rows * _REMAP_WIDTH,) + texture.shape[1:])[:n]
        image[py, px] = values.astype(image.dtype) if np.issubdtype(image.dtype, np.floating) \
            else np.clip(np.round(values), 0, np.iinfo(image.dtype).max).astype(image.dtype)
        painted[py, px] = True
        return image, painted

    def _extended_frame(self, texture):
        return texture[self._nearest_pixel()].astype(np.float32)
