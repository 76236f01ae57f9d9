"""The image an ASM searches: the face cropped, brought to the model's scale, and its Gaussian pyramid.

Faces are first brought to a fixed *reference scale* (by default a face
size of 150 pixels): the crop around the start is scaled once so the face
has that size, and the pyramid (``cv2.pyrDown``) is built on the crop. A
pixel ``p`` of the crop sits at ``p / 2**l`` on level ``l`` (pyrDown keeps
the centre of its pixel ``i`` on the source's ``2 i``).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..validation import as_gray, check_image

__all__ = ["crop_pyramid", "MAX_ENLARGEMENT"]

#: A start far smaller than the model's face is enlarged at most this much
#: (its fit is then poor, but bounded in memory and time).
MAX_ENLARGEMENT = 4.0


def crop_pyramid(image: np.ndarray, shape: np.ndarray, f: float, pad: float, n_levels: int,
                 name: str = "image") -> tuple[list[np.ndarray], float, np.ndarray]:
    """Crop `image` around `shape` (+ `pad` pixels), scale it by about `f`, build the pyramid.

    Only the crop is converted to gray (:func:`~aam.validation.as_gray`): a
    fit reads the pixels it uses and no others. Large reductions go through
    ``cv2.pyrDown`` first (fast and anti-aliased), the rest is a bilinear
    ``cv2.resize``.

    Returns
    -------
    pyramid : list of (H, W) float32
        Finest level first.
    scale : float
    shift : (2,) ndarray
        A point ``p`` of the image is at ``(p * scale + shift) / 2**l`` on level ``l``.
    """
    h, w = check_image(image, name)
    lo, hi = shape.min(axis=0) - pad, shape.max(axis=0) + pad
    x0, y0 = int(max(0, np.floor(lo[0]))), int(max(0, np.floor(lo[1])))
    x1, y1 = int(min(w, np.ceil(hi[0]) + 1)), int(min(h, np.ceil(hi[1]) + 1))
    if x1 - x0 < 4 or y1 - y0 < 4:      # shape (almost) off the image, or a dot: keep all of it, unenlarged
        x0, y0, x1, y1 = 0, 0, w, h
        f = min(f, 1.0)
    f = min(f, MAX_ENLARGEMENT)
    crop = as_gray(image[y0:y1, x0:x1], name)
    scale, shift = 1.0, -np.array([x0, y0], dtype=np.float64)
    while f < 0.75 and min(crop.shape) >= 8:
        crop = cv2.pyrDown(crop)
        f, scale, shift = 2.0 * f, 0.5 * scale, 0.5 * shift
    if abs(f - 1.0) > 1e-3 and min(crop.shape) * f >= 4:
        crop = cv2.resize(crop, (0, 0), fx=f, fy=f, interpolation=cv2.INTER_LINEAR)
        scale, shift = scale * f, (shift + 0.5) * f - 0.5
    pyramid = [np.ascontiguousarray(crop)]
    for _ in range(1, n_levels):
        if min(pyramid[-1].shape) < 2:
            pyramid.append(pyramid[-1])
        else:
            pyramid.append(cv2.pyrDown(pyramid[-1]))
    return pyramid, scale, shift
