"""What a fit reads of an image: its region, and each level's view of it.

A fit converts to gray only the part of the image around its start (a face
in a large video frame is a small part of it), averaged once over blocks
to about the finest level's resolution (:func:`fit_region`). Each level
then crops the region around the current shape and finishes the reduction
so that the face is at the scale of that level's reference frame, and
computes the model's features there (:func:`level_view`): a level never
samples an image much finer than its frame, which would alias.
"""

from __future__ import annotations

import numpy as np

from ..errors import ImageError
from ..features.igo import gradient_orientations
from ..features.resize import downscale_rows
from ..geometry import fitted_scale
from ..jit import kernel
from ..validation import as_gray_region

__all__ = ["fit_region", "level_view", "crop_box", "make_view", "VIEW_PAD", "FIT_SLACK"]

#: Margin of a level's view around the shape, in face sizes (plus 8 pixels).
VIEW_PAD = 0.6
#: How far, in face sizes, a fit may move beyond the start's views: the part
#: of the image converted to gray (once per fit) is the start's box with
#: ``VIEW_PAD + FIT_SLACK`` face sizes around it.
FIT_SLACK = 0.5


def fit_region(image: np.ndarray, shape: np.ndarray, fine_scale: float,
               model_mean: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """The part of `image` a fit from `shape` reads, as float gray, its origin and block size.

    Only that part is converted and checked; the whole image when the shape
    lies (almost) off it. It is averaged once over blocks of ``k`` x ``k``
    pixels, ``k`` the whole part of the reduction the finest level needs at
    this start (at `fine_scale`, that level's frame scale), so each level's
    view only finishes the reduction on a small image. `image` has passed
    :func:`~aam.validation.check_image`.

    Returns
    -------
    region : (h, w) float32
    origin : (2,) ndarray
        The image position of the region's first block's corner pixel.
    k : int
        The block size: image point ``p`` is ``(p - origin + 0.5) / k - 0.5`` in the region.

    Raises
    ------
    ImageError
        When the region is smaller than 2 x 2 (the kernels read 2 x 2 neighbourhoods).
    """
    box = crop_box(shape, VIEW_PAD + FIT_SLACK, 16.0, image.shape[1], image.shape[0])
    k = int(np.floor(fitted_scale(model_mean, shape) / fine_scale + 1e-9))
    k = max(1, min(k, (box[2] - box[0]) // 2, (box[3] - box[1]) // 2))
    region = as_gray_region(image, box, k)
    if min(region.shape) < 2:                   # the kernels read 2 x 2 neighbourhoods
        raise ImageError(f"image: {region.shape[1]} x {region.shape[0]} pixels is too small to fit a model to")
    return region, np.array(box[:2], float), k


def level_view(gray: np.ndarray, shape: np.ndarray, ref_scale: float, model_mean: np.ndarray, features: str,
               origin=(0.0, 0.0), block: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Crop around `shape` and downscale so the face matches the frame's resolution (:func:`make_view`).

    `gray` is the part of the image whose top-left pixel is at `origin`,
    averaged over `block` x `block` pixel blocks (:func:`fit_region`, which
    also checks it is at least 2 x 2); `shape` is in image coordinates.

    Returns
    -------
    view : ndarray
        The feature image, ``(h, w, 2)`` for IGO, ``(h, w)`` for intensities.
    offset, f : (2,) ndarray
        The map from the image: ``p_level = (p - offset + 0.5) * f - 0.5``.
    """
    local = (shape - origin + 0.5) / block - 0.5
    view, x0, y0, fx, fy = make_view(gray, local, model_mean, ref_scale, VIEW_PAD, 8.0 / block, features == "igo")
    offset = np.array([x0 * block + origin[0], y0 * block + origin[1]])
    return (view if features == "igo" else view[:, :, 0]), offset, np.array([fx / block, fy / block])


# -- compiled kernels -----------------------------------------------------------------

@kernel
def crop_box(points, pad_sizes, pad_pixels, width, height):
    """``(x0, y0, x1, y1)``: the bounding box of `points` grown by `pad_sizes` times its
    larger side plus `pad_pixels`, clipped to a `width` x `height` image; the whole image
    when less than 2 x 2 pixels of the box are on it."""
    lo_x, lo_y, hi_x, hi_y = np.inf, np.inf, -np.inf, -np.inf
    for i in range(points.shape[0]):
        lo_x, hi_x = min(lo_x, points[i, 0]), max(hi_x, points[i, 0])
        lo_y, hi_y = min(lo_y, points[i, 1]), max(hi_y, points[i, 1])
    pad = pad_sizes * max(hi_x - lo_x, hi_y - lo_y) + pad_pixels
    x0, y0 = int(max(0.0, np.floor(lo_x - pad))), int(max(0.0, np.floor(lo_y - pad)))
    x1 = int(min(float(width), np.ceil(hi_x + pad) + 1.0))
    y1 = int(min(float(height), np.ceil(hi_y + pad) + 1.0))
    if x1 - x0 < 2 or y1 - y0 < 2:          # (almost) entirely off the image
        return 0, 0, width, height
    return x0, y0, x1, y1


@kernel
def make_view(gray, shape, mean, ref_scale, pad_sizes, pad_pixels, igo):
    """A level's view of `gray` around `shape`: cropped, downscaled so the face's scale is at
    most `ref_scale` (the frame's), and as IGO features when `igo`.

    Parameters
    ----------
    gray : (H, W) float32, C-contiguous
    shape : (N, 2) float64, in `gray`'s pixels
    mean : (N, 2) float64
        The model's mean shape (the face's scale is that of the similarity from it).
    ref_scale, pad_sizes, pad_pixels : float
        The frame's scale; the crop's margin (:func:`crop_box`).
    igo : bool

    Returns
    -------
    view : (h, w, C) float32
        C = 2 with `igo`, else 1 (the gray levels).
    x0, y0 : int
        The crop's corner in `gray`.
    fx, fy : float
        The factors applied: point ``p`` of `gray` is ``(p - (x0, y0) + 0.5) * (fx, fy) - 0.5`` in the view.
    """
    f = min(1.0, ref_scale / max(fitted_scale(mean, shape), 1e-9))
    x0, y0, x1, y1 = crop_box(shape, pad_sizes, pad_pixels, gray.shape[1], gray.shape[0])
    rows = gray[y0:y1]
    if f >= 0.999:
        small, fx, fy = np.ascontiguousarray(rows[:, x0:x1]), 1.0, 1.0
    else:
        small, fx, fy = downscale_rows(rows, x0, x1 - x0, f)
    h, w = small.shape
    if igo:
        view = np.empty((h, w, 2), np.float32)
        gradient_orientations(small, view)
    else:
        view = small.reshape(h, w, 1)
    return view, x0, y0, fx, fy
