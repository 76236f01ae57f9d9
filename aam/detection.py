"""Face detection with OpenCV's Haar cascade, for starting fits and tracks.

Examples
--------
>>> image, truth = aam.load_dataset("data/synthetic/test")[0]
>>> faces = detect_faces(image)
>>> faces.tolist()
[[79, 10, 144, 144]]
>>> best_match(faces, aam.evaluation.bounding_box(truth)).tolist()      # the face of these landmarks
[79.0, 10.0, 144.0, 144.0]
"""

from __future__ import annotations

import os

import cv2
import numpy as np
from numpy.typing import ArrayLike

from .errors import AAMError, ParameterError, ParameterTypeError, ShapeError
from .validation import as_count, as_gray, as_list, as_number

__all__ = ["detect_faces", "best_match"]

_CASCADES = {}


def _cascade(name):
    """The loaded cascade of file `name` in ``cv2.data.haarcascades`` (loaded once)."""
    if name not in _CASCADES:
        path = os.path.join(cv2.data.haarcascades, name)
        cascade = cv2.CascadeClassifier(path)
        if cascade.empty():
            raise AAMError(f"{path}: cannot load the Haar cascade")
        _CASCADES[name] = cascade
    return _CASCADES[name]


def detect_faces(image: np.ndarray, *, scale_factor: float = 1.1, min_neighbors: int = 4,
                 min_size: tuple[int, int] = (30, 30),
                 cascade: str = "haarcascade_frontalface_default.xml") -> np.ndarray:
    """Detect frontal faces; boxes ``(x, y, w, h)``, largest first.

    Parameters
    ----------
    image : ndarray
        Gray or BGR, as OpenCV loads it.
    scale_factor, min_neighbors, min_size
        As for ``cv2.CascadeClassifier.detectMultiScale``.
    cascade : str
        File name in ``cv2.data.haarcascades``.

    Returns
    -------
    (K, 4) int ndarray
        ``(x, y, w, h)`` per face; ``(0, 4)`` when there is none.

    Raises
    ------
    ImageError
        When `image` is not an image.
    ParameterError
        For a `scale_factor` not above 1, a negative count or size, a `cascade` that is a path.
    AAMError
        When the cascade file cannot be loaded.
    """
    scale_factor = as_number(scale_factor, "scale_factor", 1.0, open_minimum=True)
    min_neighbors = as_count(min_neighbors, "min_neighbors")
    size = as_list(min_size, "min_size")
    if len(size) != 2:
        raise ParameterError(f"min_size: expected (width, height), got {min_size!r}")
    size = tuple(as_count(v, "min_size") for v in size)
    if not isinstance(cascade, str):
        raise ParameterTypeError(f"cascade: expected a file name, got {cascade!r}")
    if not cascade or os.path.basename(cascade) != cascade:
        raise ParameterError(f"cascade: expected a file name in cv2.data.haarcascades, not a path, got {cascade!r}")
    gray = as_gray(image)
    gray8 = np.clip(gray, 0, 255).astype(np.uint8)
    faces = _cascade(cascade).detectMultiScale(gray8, scaleFactor=scale_factor, minNeighbors=min_neighbors,
                                               minSize=size)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 4)
    return faces[np.argsort(-faces[:, 2] * faces[:, 3], kind="stable")]


def best_match(boxes: ArrayLike, reference: ArrayLike) -> np.ndarray | None:
    """The box of `boxes` overlapping `reference` most (intersection over union), or None.

    Parameters
    ----------
    boxes : (K, 4) array_like
        Candidate boxes ``(x, y, w, h)``, a detector's say.
    reference : (4,) array_like
        The box to match, ``(x, y, w, h)``.

    Returns
    -------
    (4,) float ndarray or None
        The best candidate, or None when there is none or it overlaps
        `reference` by 20% (IoU) or less.
    """
    try:
        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    except (TypeError, ValueError):
        raise ShapeError(f"boxes: expected (K, 4) boxes (x, y, w, h), got {boxes!r}") from None
    if not (np.all(np.isfinite(boxes)) and np.all(boxes[:, 2:] > 0)):
        raise ShapeError("boxes: widths and heights must be positive and finite")
    try:
        x, y, w, h = np.asarray(reference, dtype=np.float64)
    except (TypeError, ValueError):
        raise ShapeError(f"reference: expected a box (x, y, w, h), got {reference!r}") from None
    if not (np.isfinite([x, y, w, h]).all() and w > 0 and h > 0):
        raise ShapeError(f"reference: width and height must be positive and finite, got {[x, y, w, h]}")
    if len(boxes) == 0:
        return None
    ix = np.clip(np.minimum(boxes[:, 0] + boxes[:, 2], x + w) - np.maximum(boxes[:, 0], x), 0, None)
    iy = np.clip(np.minimum(boxes[:, 1] + boxes[:, 3], y + h) - np.maximum(boxes[:, 1], y), 0, None)
    inter = ix * iy
    iou = inter / (boxes[:, 2] * boxes[:, 3] + w * h - inter)
    i = int(np.argmax(iou))
    return boxes[i] if iou[i] > 0.2 else None

