"""An edited point of the space, rendered into the photograph it was fitted on.

:func:`edit_photo` moves the photo's pixels from the fitted landmarks to those of the edited shape
coordinates (:func:`aam.space.warp_face`), then, for an intensity model whose texture coordinates
changed, adds the texture change (:func:`aam.space.blend_texture_edit`).

Examples
--------
>>> data = aam.load_dataset("data/synthetic/train")
>>> model = aam.AAM.train(data.images[:12], data.shapes[:12], detector=False, features="intensity",
...                       start_regression=False, frame_pixels=800)
>>> image, points = data[0]
>>> from aam.space import face_point, mode_direction
>>> face = face_point(model, points, image)
>>> edited, new_points = edit_photo(model, image, face, c=face.c + mode_direction(model, 0).vector)
>>> edited.shape == image.shape, bool(np.abs(new_points - points).max() > 1)
(True, True)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..validation import as_bool, as_vector
from .morph import FacePoint, shape_model_of, triangles_of
from .render import RING, blend_texture_edit, warp_face

__all__ = ["edit_photo"]


def edit_photo(model, image: np.ndarray, face: FacePoint, *, c: ArrayLike | None = None, b: ArrayLike | None = None,
               pose: ArrayLike | None = None, ring: float = RING, appearance: bool = True
               ) -> tuple[np.ndarray, np.ndarray]:
    """Render the face `face` of `image` with new coordinates.

    Parameters
    ----------
    model : AAM or ASM
    image : ndarray
        The photo the face was fitted on.
    face : FacePoint
        Its point (:func:`aam.space.face_point`).
    c, b, pose : array_like, optional
        The new shape and texture coordinates and pose (the face's own where not given).
    ring : float
        Width of the ring the geometry edit fades out in (:func:`aam.space.face_ring`).
    appearance : bool
        Also render the change of `b` (intensity models; ignored when `b` is the face's own).

    Returns
    -------
    image : ndarray
        The edited photo, of `image`'s shape and dtype.
    points : (N, 2) ndarray
        The edited landmarks.

    Raises
    ------
    ParameterError
        When the edited face leaves the image or folds (:func:`warp_face`), or a texture edit is
        asked of a model not on intensities.
    """
    sm = shape_model_of(model)
    appearance = as_bool(appearance, "appearance")
    c = face.c if c is None else as_vector(c, "c", length=len(face.c))
    new_points = face.points(sm, c, pose)
    out = warp_face(image, face.points(sm), new_points, triangles_of(model), ring=ring)
    if b is not None and appearance:
        b = as_vector(b, "b", length=len(face.b))
        if not np.array_equal(b, face.b):
            out = blend_texture_edit(model, out, new_points, face.b, b)
    return out, new_points
