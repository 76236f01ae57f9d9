"""Recognition in identity coordinates: compare two faces, identify a probe among a gallery.

Faces are compared by :meth:`aam.space.IdentityModel.distance` (identity differences against the
within-person spread), so that a turned head or a smile, which the expression basis holds, does not
make a person look like someone else.

Examples
--------
>>> rng = np.random.default_rng(1)
>>> who = rng.normal(size=(10, 4)) * [3, 3, 0, 0]
>>> x = (who[:, None] + rng.normal(size=(10, 4, 4)) * [0.2, 0.2, 2, 2]).reshape(-1, 4)
>>> persons = np.repeat(np.arange(10), 4)
>>> model = IdentityModel.train(x, persons, n_identity=2, n_expression=2)
>>> gallery, probes = x[0::4], np.delete(x, np.s_[0::4], axis=0)
>>> rank1_rate(model, gallery, np.arange(10), probes, np.delete(persons, np.s_[0::4]))  # 28 of 30
0.9333333333333333
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterTypeError, ShapeError
from .identity import IdentityModel

__all__ = ["compare", "identify", "rank1_rate"]


def _model(model):
    if not isinstance(model, IdentityModel):
        raise ParameterTypeError(f"model: expected an aam.space.IdentityModel, got {type(model).__name__}")
    return model


def compare(model: IdentityModel, x1: ArrayLike, x2: ArrayLike) -> float:
    """The identity distance between two faces' coordinates (0: the same identity)."""
    return float(_model(model).distance(x1, x2))


def identify(model: IdentityModel, probe: ArrayLike, gallery: ArrayLike, labels) -> tuple[object, np.ndarray]:
    """Who of the `gallery` (rows of coordinates, one label each) the `probe` is.

    Returns
    -------
    label
        The label of the nearest gallery face.
    distances : (G,) ndarray
        The probe's identity distance to each gallery face.

    Raises
    ------
    ShapeError
        For labels of another length than the gallery, or coordinates of another size than the model's.
    """
    gallery = np.atleast_2d(np.asarray(gallery, dtype=np.float64))
    labels = list(labels)
    if len(labels) != len(gallery) or not labels:
        raise ShapeError(f"labels: {len(labels)} given for a gallery of {len(gallery)} faces")
    distances = _model(model).distance(np.asarray(probe, dtype=np.float64)[None], gallery)
    return labels[int(np.argmin(distances))], distances


def rank1_rate(model: IdentityModel, gallery: ArrayLike, gallery_labels, probes: ArrayLike, probe_labels) -> float:
    """The share of `probes` whose nearest gallery face (:func:`identify`) is of their own label."""
    probes = np.atleast_2d(np.asarray(probes, dtype=np.float64))
    probe_labels = list(probe_labels)
    if len(probe_labels) != len(probes):
        raise ShapeError(f"probe_labels: {len(probe_labels)} given for {len(probes)} probes")
    hits = [identify(model, p, gallery, gallery_labels)[0] == who for p, who in zip(probes, probe_labels)]
    return float(np.mean(hits))
