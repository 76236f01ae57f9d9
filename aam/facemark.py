"""An adapter with the interface of OpenCV's ``cv2.face.Facemark``.

A Facemark user switches in one line::

    facemark = aam.createFacemarkAAM(aam.load_model("model.npz"))
    ok, landmarks = facemark.fit(image, faces)     # faces from a detector
"""

import numpy as np

from .errors import AAMError

__all__ = ["FacemarkAAM", "createFacemarkAAM"]


class FacemarkAAM:
    """``fit(image, faces) -> (ok, landmarks)`` as ``cv2.face.Facemark.fit``.

    Parameters
    ----------
    model : AAM (or any model with ``fit(image, box=...)``)
    box_kind : {"detector", "landmarks"}
        What the boxes passed to :meth:`fit` are. Detector boxes use the
        detector relation learnt at training when the model has one.
    **fit_options
        Passed to ``model.fit`` (``method``, ``criteria``, ...).
    """

    def __init__(self, model, box_kind="detector", **fit_options):
        self.model = model
        self.box_kind = box_kind
        self.fit_options = fit_options
        self.last_results = []

    def loadModel(self, path):
        """Load a model file (Facemark's ``loadModel``)."""
        from .model import load_model

        self.model = load_model(path)

    def fit(self, image, faces):
        """Fit every face box; returns ``(ok, [ (1, N, 2) float32 arrays ])``."""
        faces = np.asarray(faces, dtype=np.float64).reshape(-1, 4)
        landmarks, self.last_results = [], []
        relations = getattr(self.model, "meta", {}).get("box_init", {})
        kind = self.box_kind if relations.get(self.box_kind) is not None else "landmarks"
        for box in faces:
            initial = self.model.shape_from_box(box, kind=kind)
            result = self.model.fit(image, initial_shape=initial, keep_history=False, **self.fit_options)
            self.last_results.append(result)
            landmarks.append(result.as_facemark())
        return len(landmarks) > 0, landmarks


def createFacemarkAAM(model=None, **fit_options):
    """Create a Facemark-style fitter around an `aam` model (or load it later)."""
    if model is not None and not hasattr(model, "fit"):
        raise AAMError("createFacemarkAAM: model must be an aam model (use aam.load_model)")
    return FacemarkAAM(model, **fit_options)
