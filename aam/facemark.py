"""An adapter with the interface of OpenCV's ``cv2.face.Facemark``.

A Facemark user switches in one line::

    facemark = aam.createFacemarkAAM("face68")       # the bundled model, or a model file, or a model
    ok, landmarks = facemark.fit(image, aam.detect_faces(image))

Examples
--------
>>> data = aam.load_dataset("data/synthetic/train")
>>> model = aam.AAM.train(data.images[:20], data.shapes[:20], detector=False,
...                       start_regression={"n_samples": 2})
>>> facemark = createFacemarkAAM(model, box_kind="landmarks")
>>> image, truth = data[0]
>>> ok, landmarks = facemark.fit(image, np.array([aam.evaluation.bounding_box(truth)]))
>>> ok, landmarks[0].shape, landmarks[0].dtype
(True, (1, 68, 2), dtype('float32'))
"""

from __future__ import annotations

import inspect
import os

import numpy as np

from .boxes import BOX_KINDS, check_box
from .errors import ParameterError, ParameterTypeError, ShapeError
from .fitting.protocol import LandmarkModel
from .loading import load_model
from .validation import as_choice

__all__ = ["FacemarkAAM", "createFacemarkAAM"]

#: What the adapter's fit gives ``model.fit`` itself (not options): the image, the start, no history.
_GIVEN = ("image", "box", "initial_shape", "keep_history")


class FacemarkAAM:
    """``fit(image, faces) -> (ok, landmarks)`` as ``cv2.face.Facemark.fit``.

    Parameters
    ----------
    model : aam.AAM, aam.ASM, str or path-like, optional
        Any :class:`~aam.fitting.protocol.LandmarkModel`, or what
        :func:`aam.load_model` loads (a bundled model's name such as
        ``"face68"``, or a model file); or load one later with :meth:`loadModel`.
    box_kind : {"detector", "landmarks"}
        What the boxes passed to :meth:`fit` are. Detector boxes use the
        detector relation learnt at training when the model has one.
    **fit_options
        Passed to ``model.fit`` (``method``, ``criteria``, ...).
    """

    def __init__(self, model: LandmarkModel | str | os.PathLike | None = None, box_kind: str = "detector",
                 **fit_options):
        if isinstance(model, (str, os.PathLike)):
            model = load_model(model)
        if model is not None and not isinstance(model, LandmarkModel):
            raise ParameterTypeError(f"model: expected an aam model (use aam.load_model), got {type(model).__name__}")
        self.box_kind = as_choice(box_kind, BOX_KINDS, "box_kind")
        self.fit_options = fit_options
        self.model = None if model is None else self._checked(model)
        self.last_results = []

    def _checked(self, model):
        """`model`, once :attr:`fit_options` are options its ``fit`` takes (the adapter gives the start itself)."""
        taken = set(inspect.signature(model.fit).parameters) - set(_GIVEN)
        unknown = sorted(set(self.fit_options) - taken)
        if unknown:
            raise ParameterError(f"fit_options: {', '.join(unknown)} not taken by an adapter's fit (it takes "
                                 f"{', '.join(sorted(taken))})")
        return model

    def loadModel(self, path: str | os.PathLike) -> None:
        """Load a model: a bundled one by name or a model file (Facemark's ``loadModel``)."""
        self.model = self._checked(load_model(path))

    def fit(self, image: np.ndarray, faces) -> tuple[bool, list[np.ndarray]]:
        """Fit every face box ``(x, y, w, h)``; returns ``(ok, [ (1, N, 2) float32 arrays ])``."""
        if self.model is None:
            raise ParameterTypeError("facemark: no model (give one to createFacemarkAAM or call loadModel)")
        try:
            rows = np.asarray(faces, dtype=np.float64).reshape(-1, 4)
        except (TypeError, ValueError):
            raise ShapeError(f"faces: expected (K, 4) boxes (x, y, w, h), got {faces!r}") from None
        faces = [check_box(box, name="faces") for box in rows]
        landmarks, self.last_results = [], []
        relations = self.model.meta.get("box_init", {})
        kind = self.box_kind if relations.get(self.box_kind) is not None else "landmarks"
        for box in faces:
            initial = self.model.shape_from_box(box, kind=kind)
            result = self.model.fit(image, initial_shape=initial, keep_history=False, **self.fit_options)
            self.last_results.append(result)
            landmarks.append(result.as_facemark())
        return len(landmarks) > 0, landmarks


def createFacemarkAAM(model: LandmarkModel | str | os.PathLike | None = None, **fit_options) -> FacemarkAAM:
    """Create a Facemark-style fitter around an `aam` model, a bundled model's name or a model file
    (or load it later with ``loadModel``)."""
    return FacemarkAAM(model, **fit_options)
