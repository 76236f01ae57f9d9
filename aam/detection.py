"""Face detection with OpenCV's Haar cascade, for starting fits and tracks."""

import os

import cv2
import numpy as np

from .errors import AAMError
from .validation import as_gray

__all__ = ["detect_faces", "best_match"]

_CASCADES = {}


def _cascade(name):
    if name not in _CASCADES:
        path = os.path.join(cv2.data.haarcascades, name)
        cascade = cv2.CascadeClassifier(path)
        if cascade.empty():
            raise AAMError(f"{path}: cannot load the Haar cascade")
        _CASCADES[name] = cascade
    return _CASCADES[name]


def detect_faces(image, scale_factor=1.1, min_neighbors=4, min_size=(30, 30),
                 cascade="haarcascade_frontalface_default.xml"):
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
    """
    gray = as_gray(image)
    gray8 = np.clip(gray, 0, 255).astype(np.uint8)
    faces = _cascade(cascade).detectMultiScale(gray8, scaleFactor=scale_factor, minNeighbors=min_neighbors,
                                               minSize=tuple(int(v) for v in min_size))
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 4)
    return faces[np.argsort(-faces[:, 2] * faces[:, 3], kind="stable")]


def best_match(boxes, reference):
    """The box of `boxes` overlapping `reference` most (intersection over union), or None."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    if len(boxes) == 0:
        return None
    x, y, w, h = np.asarray(reference, dtype=np.float64)
    ix = np.clip(np.minimum(boxes[:, 0] + boxes[:, 2], x + w) - np.maximum(boxes[:, 0], x), 0, None)
    iy = np.clip(np.minimum(boxes[:, 1] + boxes[:, 3], y + h) - np.maximum(boxes[:, 1], y), 0, None)
    inter = ix * iy
    iou = inter / (boxes[:, 2] * boxes[:, 3] + w * h - inter)
    i = int(np.argmax(iou))
    return boxes[i] if iou[i] > 0.2 else None
