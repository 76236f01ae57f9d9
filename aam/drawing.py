"""Drawing landmarks and fits onto images (OpenCV, BGR uint8).

Examples
--------
>>> canvas = to_bgr8(np.zeros((40, 60)))                    # gray float -> BGR uint8
>>> canvas.shape, canvas.dtype
((40, 60, 3), dtype('uint8'))
>>> points = np.array([[10.0, 10.0], [50.0, 10.0], [30.0, 30.0]])
>>> out = draw_landmarks(canvas, points, [((0, 1, 2), True)])    # a closed contour through the points
>>> out is canvas, canvas[10, 10].tolist()                        # in place, green dots
(True, [60, 220, 60])
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import ArrayLike

from .fitting.result import FitResult
from .validation import check_image

__all__ = ["to_bgr8", "draw_landmarks", "draw_fit", "draw_label"]

GREEN, RED, YELLOW, CYAN = (60, 220, 60), (60, 60, 235), (0, 220, 255), (230, 200, 40)


def to_bgr8(image: ArrayLike) -> np.ndarray:
    """A BGR uint8 copy of a gray/BGR uint8/float image, for drawing.

    Float values are rounded and clipped to [0, 255]; a BGRA image loses
    its alpha channel.
    """
    img = np.asarray(image)
    check_image(img)
    if img.dtype != np.uint8:
        img = np.clip(np.round(img), 0, 255).astype(np.uint8)
    if img.ndim == 2:
        return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return img.copy()


def draw_landmarks(image: np.ndarray, points: ArrayLike, contours: Sequence | None = None,
                   color: tuple[int, int, int] = GREEN, *, radius: int | None = None, numbers: bool = False,
                   thickness: int = 1) -> np.ndarray:
    """Draw points (and their contours) onto a BGR uint8 image, in place; returns it.

    Parameters
    ----------
    image : (H, W, 3) uint8 ndarray
        Drawn on (see :func:`to_bgr8` for a copy of any image).
    points : (N, 2) array_like
        ``(x, y)`` pixel coordinates; drawn with sub-pixel precision.
    contours : sequence of (indices, closed), optional
        Polylines through the points, as models and datasets hold them.
    color : (B, G, R)
    radius : int, optional
        Of the dots; default about 1/300 of the image's larger side.
    numbers : bool
        Also write each point's 0-based index next to it.
    thickness : int
        Of the contour lines.
    """
    check_image(image)
    pts = np.asarray(points, dtype=np.float64)
    h, w = image.shape[:2]
    if radius is None:
        radius = max(1, int(round(max(h, w) / 300)))
    shift = 4
    fixed = np.round(pts * (1 << shift)).astype(np.int32)
    for idx, closed in contours or []:
        poly = fixed[list(idx)]
        cv2.polylines(image, [poly], bool(closed), color, thickness, cv2.LINE_AA, shift)
    for i, p in enumerate(fixed):
        cv2.circle(image, (int(p[0]), int(p[1])), radius << shift, color, -1, cv2.LINE_AA, shift)
        if numbers:
            cv2.putText(image, str(i), (int(pts[i, 0]) + 2, int(pts[i, 1]) - 2), cv2.FONT_HERSHEY_SIMPLEX,
                        0.3, color, 1, cv2.LINE_AA)
    return image


def draw_fit(image: ArrayLike, result: FitResult, contours: Sequence | None = None,
             ground_truth: ArrayLike | None = None, *, label: str | None = None) -> np.ndarray:
    """An overlay of a fit: start (yellow), result (green), ground truth (red, if given).

    Returns a new BGR uint8 image, labelled with `label` (default: the
    method, the status and the time of the fit).

    Examples
    --------
    >>> data = aam.load_dataset("data/synthetic/train")
    >>> model = aam.AAM.train(data.images[:20], data.shapes[:20], detector=False,
    ...                       start_regression={"n_samples": 2})
    >>> image, truth = data[0]
    >>> result = model.fit(image, box=aam.evaluation.bounding_box(truth))
    >>> overlay = draw_fit(image, result, model.contours, truth)
    >>> overlay.shape, overlay.dtype, overlay is image
    ((256, 256, 3), dtype('uint8'), False)
    """
    out = to_bgr8(image)
    draw_landmarks(out, result.initial_points, None, YELLOW, radius=1)
    if ground_truth is not None:
        draw_landmarks(out, ground_truth, contours, RED, radius=1)
    draw_landmarks(out, result.points, contours, GREEN)
    return draw_label(out, label or f"{result.method} {result.status} {result.time_ms:.1f} ms")


def draw_label(image: np.ndarray, text: str, colour: tuple[int, int, int] = (255, 255, 255)) -> np.ndarray:
    """Write `text` in the top-left corner, outlined in black so it reads on any background (in place)."""
    check_image(image)
    cv2.putText(image, text, (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(image, text, (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)
    return image
