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

from ..errors import ImageError, ShapeError
from ..geometry import fitted_scale
from ..validation import as_gray_region
from .views_loops import crop_box, make_start_views, make_view

__all__ = ["fit_region", "level_view", "start_views", "crop_box", "make_view", "VIEW_PAD", "FIT_SLACK"]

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


def start_views(gray: np.ndarray, starts, fine_scale: float, coarse_scale: float, model_mean: np.ndarray,
                features: str) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The coarsest level's view ``(view, offset, f)`` a fit from each of `starts` makes: as
    :func:`fit_region` at `fine_scale` and then :func:`level_view` at `coarse_scale` make it, bit for
    bit, in compiled code that holds the GIL only to allocate, so that threads make views side by
    side (a training's displaced starts; one start's view this way takes half the time).

    Parameters
    ----------
    gray : (H, W) ndarray
        One gray channel, uint8, uint16 or float32 (:func:`~aam.validation.gray_channel`'s).
    starts : (K, N, 2) array_like
        Finite shapes, in the image's pixels.
    fine_scale, coarse_scale : float
        The finest and the coarsest levels' frame scales.
    model_mean : (N, 2) ndarray
    features : str

    Raises
    ------
    ShapeError
        For starts of another number of points than the mean, or not finite.
    ImageError
        For a float image with a non-finite pixel, or a start whose region is smaller than 2 x 2.
    """
    mean = np.ascontiguousarray(model_mean, dtype=np.float64)
    starts = np.ascontiguousarray(starts, dtype=np.float64)
    if starts.ndim != 3 or starts.shape[1:] != mean.shape or not np.all(np.isfinite(starts)):
        raise ShapeError(f"starts: expected finite (K, {len(mean)}, 2) shapes, got shape {starts.shape}")
    if gray.dtype.kind == "f" and not (np.isfinite(gray.min()) and np.isfinite(gray.max())):
        raise ImageError("image: contains NaN or inf")
    made = make_start_views(np.ascontiguousarray(gray, dtype=np.float32), 257.0 if gray.dtype == np.uint16 else 1.0,
                            starts, mean, fine_scale, coarse_scale, VIEW_PAD + FIT_SLACK, VIEW_PAD, features == "igo")
    views = []
    for start, view in zip(starts, made):
        if view is None:
            raise ImageError(f"image: {gray.shape[1]} x {gray.shape[0]} pixels: the region a fit from "
                             f"{np.round(start.mean(axis=0), 1).tolist()} reads is smaller than 2 x 2")
        view, x0, y0, ox, oy, k, fx, fy = view
        views.append((view if features == "igo" else view[:, :, 0], np.array([x0 * k + ox, y0 * k + oy], float),
                      np.array([fx / k, fy / k])))
    return views
