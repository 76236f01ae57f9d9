"""Face boxes and shapes: where a model's mean shape sits in a box ``(x, y, w, h)``.

A fit from a box starts from the mean shape placed in it. Training learns
how: the *box relation* ``[k, ox, oy]`` puts the mean at scale
``k (w + h) / 2`` with its centre at ``(x + w/2 + ox w, y + h/2 + oy h)``,
the medians over the training set of the similarity taking the mean onto
each shape. One relation is learnt for landmark bounding boxes and, when
the face detector finds the training faces, one for its boxes; the model
records which detector that was (:func:`detector_name`), and a fit given no
box detects the face with it (:func:`detected_faces`).

Examples
--------
>>> mean = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
>>> shapes = [mean * 40 + [100, 80], mean * 60 + [50, 50]]
>>> relation = box_relation(mean, shapes, [bounding_box(s) for s in shapes])
>>> np.round(relation, 6).tolist()
[1.0, 0.0, 0.0]
>>> shape_in_box(mean, (10, 20, 30, 30), relation).tolist()
[[10.0, 20.0], [40.0, 20.0], [40.0, 50.0], [10.0, 50.0]]
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .detection import DEFAULT_DETECTOR, detect_face_of, detect_faces
from .errors import FitError, ParameterError, ShapeError
from .evaluation import bounding_box
from .geometry import fit_similarity
from .validation import as_count

__all__ = ["check_box", "check_relation", "box_relation", "shape_in_box", "detector_relation", "detector_name",
           "detected_faces", "BOX_KINDS"]

#: What a box given to a fit can be: a landmark bounding box, or a face detector's box.
BOX_KINDS = ("landmarks", "detector")


def check_box(box: ArrayLike, name: str = "box") -> np.ndarray:
    """`box` as a float64 ``(x, y, w, h)`` with finite values and positive width and height.

    Raises
    ------
    ShapeError
        Naming `name`, for anything else.
    """
    try:
        b = np.asarray(box, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        raise ShapeError(f"{name}: expected (x, y, w, h), got {box!r}") from None
    if b.shape != (4,):
        raise ShapeError(f"{name}: expected (x, y, w, h), got {box!r}")
    if not (np.all(np.isfinite(b)) and b[2] > 0 and b[3] > 0):
        raise ShapeError(f"{name}: width and height must be positive and finite, got {b.tolist()}")
    return b


def check_relation(relation, name: str = "box relation") -> list[float]:
    """`relation` as a box relation ``[k, ox, oy]`` (the module docstring): three finite numbers, ``k > 0``.

    Raises
    ------
    ParameterError
        Naming `name`, for anything else.
    """
    try:
        values = np.asarray(relation, dtype=np.float64)
    except (TypeError, ValueError):
        values = np.zeros(0)
    if values.shape != (3,) or not (np.all(np.isfinite(values)) and values[0] > 0):
        raise ParameterError(f"{name}: expected [k, ox, oy], three finite numbers with k > 0, got {relation!r:.80}")
    return [float(v) for v in values]


def box_relation(mean: np.ndarray, shapes, boxes) -> list[float]:
    """Learn how the mean sits in a box: ``[k, ox, oy]`` (see the module docstring), medians over the set.

    Parameters
    ----------
    mean : (N, 2) ndarray
        The shape model's mean (centred).
    shapes : sequence of (N, 2) ndarray
    boxes : sequence of (x, y, w, h)
        The box of each shape (of zero width or height for points on a line: no offset along it).
    """
    rel = []
    for s, (x, y, w, h) in zip(shapes, boxes):
        a, b, tx, ty = fit_similarity(mean, s)
        # a box of no width (height), of points on a line, centres them on the line: no offset
        rel.append([np.hypot(a, b) / (0.5 * (w + h)), (tx - x - w / 2) / w if w > 0 else 0.0,
                    (ty - y - h / 2) / h if h > 0 else 0.0])
    return [float(v) for v in np.median(np.array(rel), axis=0)]


def shape_in_box(mean: np.ndarray, box: ArrayLike, relation) -> np.ndarray:
    """The mean shape (centred, as the shape model holds it) placed in `box` by `relation`."""
    x, y, w, h = check_box(box)
    try:
        k, ox, oy = relation
    except (TypeError, ValueError):
        raise ParameterError(f"relation: expected [k, ox, oy], got {relation!r}") from None
    scale = k * 0.5 * (w + h)
    centre = np.array([x + w / 2 + ox * w, y + h / 2 + oy * h])
    return mean * scale + centre


def detector_relation(mean: np.ndarray, images, shapes, min_matches: int = 5,
                      detector: str = DEFAULT_DETECTOR, done=None, found=None) -> list[float] | None:
    """The box relation of `detector`'s boxes (:func:`aam.detect_faces`), or None when it
    finds fewer than `min_matches` of the training faces (each matched to its landmark box).
    `done`, when given, is called with 1 after each image (a progress bar's ``update``).
    `found`, when given, is each image's matched box (:func:`aam.detection.detect_face_of`, or
    None), detected already (`images` is then not read)."""
    min_matches = as_count(min_matches, "min_matches", minimum=1)
    if found is None:
        found = []
        for image, s in zip(images, shapes):
            found.append(detect_face_of(image, bounding_box(s), detector=detector))
            if done is not None:
                done(1)
    matched = [(s, box) for s, box in zip(shapes, found) if box is not None]
    if len(matched) < min(min_matches, len(shapes)):
        return None
    return box_relation(mean, [s for s, _ in matched], [box for _, box in matched])


def detector_name(meta: dict) -> str | None:
    """The detector a model's detector relation is for (models from before the name was
    recorded learnt it for Haar's boxes), or None when it has none. The name is one of
    :data:`~aam.detection.DETECTORS`: models check it when they are built or loaded."""
    relations = meta.get("box_init") or {}
    if relations.get("detector") is None:
        return None
    return relations.get("detector_name") or "haar"


def detected_faces(model, image: np.ndarray) -> tuple[np.ndarray, str]:
    """The faces for a fit given no box: the boxes ``(K, 4)`` the model's detector finds in
    `image` (:func:`detector_name`; the default detector when it has none), largest first,
    and the kind of box they are for :meth:`shape_from_box` (``"detector"``, or
    ``"landmarks"`` for a model without a detector relation).

    Raises
    ------
    FitError
        When no face is found.
    """
    name = detector_name(model.meta)
    faces = detect_faces(image, detector=name or DEFAULT_DETECTOR)
    if len(faces) == 0:
        height, width = image.shape[:2]
        raise FitError(f"image: no face detected ({width} x {height} pixels); give box= or initial_shape=")
    return faces, "detector" if name else "landmarks"
