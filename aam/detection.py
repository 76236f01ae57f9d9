"""Face detection, for starting fits and tracks: BlazeFace (default) or OpenCV's Haar cascade.

=================== ============================================================================
``"blazeface"``     both BlazeFace networks (:mod:`aam.blazeface`): faces from about 4% of the
                    image's longer side up (the long-range one on images of at least
                    :data:`FAR_RANGE_MIN_SIDE` pixels); on the 300-W crops it finds every face
                    (LFPW test 224 of 224, HELEN train 870 of 870), Haar 99.6% and 93.9%
``"blazeface-front"`` the short-range network only: faces from about a tenth of the image up, in
                    a third of the time (webcams, portraits, face crops)
``"haar"``          ``haarcascade_frontalface_default.xml``: frontal faces only, slower
=================== ============================================================================

A model records which detector its detector-box relation was learnt for
(:func:`aam.boxes.detector_name`); fits and tracks without a box use that one.

Examples
--------
>>> image, truth = aam.load_dataset("data/synthetic/test")[0]
>>> faces = detect_faces(image)
>>> faces.round().tolist()
[[93.0, 37.0, 116.0, 116.0]]
>>> best_match(faces, aam.evaluation.bounding_box(truth)).round().tolist()      # the face of these landmarks
[93.0, 37.0, 116.0, 116.0]
>>> detect_faces(image, detector="haar").tolist()
[[79.0, 10.0, 144.0, 144.0]]
"""

from __future__ import annotations

import os
import threading

import cv2
import numpy as np
from numpy.typing import ArrayLike

from .blazeface import BlazeFace
from .errors import AAMError, ParameterError, ParameterTypeError, ShapeError
from .validation import as_choice, as_count, as_gray, as_list, as_number, check_image

__all__ = ["detect_faces", "best_match", "detect_face_of", "DETECTORS", "DEFAULT_DETECTOR"]

#: The detectors :func:`detect_faces` runs.
DETECTORS = ("blazeface", "blazeface-front", "haar")
#: The detector used when none is named (and the one models learn their detector relation for).
DEFAULT_DETECTOR = "blazeface"
#: ``"blazeface"`` runs the long-range network only on images at least this long: on a smaller
#: one, a face below the short-range network's reach (a tenth of the side) is under 48 pixels,
#: too small to fit 68 landmarks to.
FAR_RANGE_MIN_SIDE = 480

#: ``"blazeface"`` adds a long-range box only where it overlaps every short-range one by at most this (IoU).
_SAME_FACE_IOU = 0.3
#: A short-range box overlapping the reference by more than this is :func:`detect_face_of`'s answer without
#: the long-range network: above ``1 - (1 - _SAME_FACE_IOU) / 2`` (with a margin), see there.
_SURE_MATCH_IOU = 0.66

_CASCADES = threading.local()


def _cascade(name):
    """The loaded cascade of file `name` in ``cv2.data.haarcascades`` (loaded once per thread, as OpenCV
    does not promise that two threads may search with one)."""
    loaded = _CASCADES.__dict__.setdefault("cascades", {})
    if name not in loaded:
        path = os.path.join(cv2.data.haarcascades, name)
        cascade = cv2.CascadeClassifier(path)
        if cascade.empty():
            raise AAMError(f"{path}: cannot load the Haar cascade")
        loaded[name] = cascade
    return loaded[name]


def detect_faces(image: np.ndarray, *, detector: str = DEFAULT_DETECTOR, min_score: float = 0.5,
                 scale_factor: float = 1.1, min_neighbors: int = 4, min_size: tuple[int, int] = (30, 30),
                 cascade: str = "haarcascade_frontalface_default.xml") -> np.ndarray:
    """Detect faces; boxes ``(x, y, w, h)``, largest first.

    Parameters
    ----------
    image : ndarray
        Gray or BGR, as OpenCV loads it.
    detector : {"blazeface", "blazeface-front", "haar"}
        Which detector (see the module's table).
    min_score : float
        BlazeFace: the score (0 to 1) a face needs.
    scale_factor, min_neighbors, min_size
        Haar: as for ``cv2.CascadeClassifier.detectMultiScale``.
    cascade : str
        Haar: the file name in ``cv2.data.haarcascades``.

    Returns
    -------
    (K, 4) float ndarray
        ``(x, y, w, h)`` per face; ``(0, 4)`` when there is none.

    Raises
    ------
    ImageError
        When `image` is not an image.
    ParameterError
        For an unknown detector, a score outside [0, 1], a `scale_factor` not above 1, a negative
        count or size, a `cascade` that is a path.
    AAMError
        When the cascade or network file cannot be loaded.
    """
    detector = as_choice(detector, DETECTORS, "detector")
    haar = _haar_options(scale_factor, min_neighbors, min_size, cascade)     # checked whichever detector runs
    min_score = as_number(min_score, "min_score", 0.0, 1.0)
    if detector == "haar":
        faces = _haar(image, *haar)
    else:
        check_image(image)
        faces, _ = BlazeFace.load("front").detect(image, min_score=min_score)
        if detector == "blazeface" and max(image.shape[:2]) >= FAR_RANGE_MIN_SIDE:
            far, _ = BlazeFace.load("back").detect(image, min_score=min_score)
            # the short-range box where both networks find a face, the long-range one where only it does
            new = [box for box in far if len(faces) == 0 or _iou(faces, box).max() <= _SAME_FACE_IOU]
            faces = np.vstack([faces] + [np.array(new).reshape(-1, 4)])
    faces = np.asarray(faces, dtype=np.float64).reshape(-1, 4)
    return faces[np.argsort(-faces[:, 2] * faces[:, 3], kind="stable")]


def _haar_options(scale_factor, min_neighbors, min_size, cascade):
    """The Haar detector's options, checked."""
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
    return scale_factor, min_neighbors, size, cascade


def _haar(image, scale_factor, min_neighbors, size, cascade):
    gray = as_gray(image)
    gray8 = np.clip(gray, 0, 255).astype(np.uint8)
    return _cascade(cascade).detectMultiScale(gray8, scaleFactor=scale_factor, minNeighbors=min_neighbors,
                                              minSize=size)


def _iou(boxes: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Intersection over union of each of `boxes` (K, 4) with `box` (4,)."""
    x, y, w, h = box
    ix = np.clip(np.minimum(boxes[:, 0] + boxes[:, 2], x + w) - np.maximum(boxes[:, 0], x), 0, None)
    iy = np.clip(np.minimum(boxes[:, 1] + boxes[:, 3], y + h) - np.maximum(boxes[:, 1], y), 0, None)
    inter = ix * iy
    return inter / (boxes[:, 2] * boxes[:, 3] + w * h - inter)


def detect_face_of(image: np.ndarray, reference: ArrayLike, *, detector: str = DEFAULT_DETECTOR) -> np.ndarray | None:
    """``best_match(detect_faces(image, detector=detector), reference)``, often at a fraction of the cost.

    For ``"blazeface"`` on a large image, the long-range network runs only when the short-range
    one's best box overlaps `reference` by at most :data:`_SURE_MATCH_IOU`. Past that, the answer
    is that box: a long-range box is kept only where it overlaps every short-range box by at most
    0.3, that is, lies at a Jaccard distance (``1 - IoU``, a metric) of at least 0.7 from the
    best one, so at least ``0.7 - d`` from `reference` when the best one is at ``d < 0.35``:
    farther than it.

    Examples
    --------
    >>> image, truth = aam.load_dataset("data/synthetic/test")[0]
    >>> detect_face_of(image, aam.evaluation.bounding_box(truth)).round().tolist()
    [93.0, 37.0, 116.0, 116.0]
    """
    detector = as_choice(detector, DETECTORS, "detector")
    if detector == "blazeface" and max(check_image(image)) >= FAR_RANGE_MIN_SIDE:
        near = best_match(detect_faces(image, detector="blazeface-front"), reference)
        if near is not None and _iou(near[None], np.asarray(reference, dtype=np.float64))[0] > _SURE_MATCH_IOU:
            return near
    return best_match(detect_faces(image, detector=detector), reference)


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
    iou = _iou(boxes, np.array([x, y, w, h]))
    i = int(np.argmax(iou))
    return boxes[i] if iou[i] > 0.2 else None

