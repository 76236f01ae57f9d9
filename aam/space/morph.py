"""Fitted faces as points of the space, and the straight line between two of them.

A :class:`FacePoint` holds a fitted face's shape coordinates ``c`` and texture coordinates ``b``
(sigma units), its pose, and what the shape model does not explain of its landmarks (the residual,
in the model's frame), so that it gives back the fitted landmarks exactly. :func:`morph_point` is the
straight line between two: ``c`` and ``b`` (and the residual) linearly, the pose in log-scale, angle
and translation. The shape coordinates of an in-between are a convex combination of the ends', so
its Mahalanobis distance is never above the larger of theirs: every in-between is a face of the
family. :func:`morph_frames` renders the line between two photographs: each warped to the
in-between shape (:func:`aam.space.warp_face`) and cross-dissolved.

Examples
--------
>>> rng = np.random.default_rng(0)
>>> base = np.array([[0, 0], [2, 0], [2, 1], [0, 1], [1, 0.5]], float)
>>> sm = aam.ShapeModel.train([base + rng.normal(0, 0.05, base.shape) for _ in range(20)], n_modes=3)
>>> pa = base * 50 + 20 + rng.normal(0, 1, base.shape)
>>> pb = base * 60 + 10 + rng.normal(0, 1, base.shape)
>>> a, b = face_point(sm, pa), face_point(sm, pb)
>>> bool(np.abs(a.points(sm) - pa).max() < 1e-6)
True
>>> middle = morph_points(sm, a, b, [0.0, 0.5, 1.0])
>>> middle.shape, bool(np.abs(middle[2] - pb).max() < 1e-6)
((3, 5, 2), True)
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterTypeError, ShapeError
from ..geometry import apply_similarity, as_similarity, invert_similarity
from ..shape_model import ShapeModel
from ..validation import as_image_size, as_number, as_points, as_vector, check_image
from ..warp import triangulate
from .render import RING, face_ring, warp_face

__all__ = ["FacePoint", "face_point", "morph_point", "morph_points", "morph_frames", "into_canvas", "shape_model_of",
           "triangles_of"]


@dataclass
class FacePoint:
    """A fitted face as a point of the space.

    Attributes
    ----------
    c : (Ks,) ndarray
        Shape coordinates (sigma units).
    b : (Kt,) ndarray
        Texture coordinates (sigma units); empty for a shape-only point.
    pose : (4,) ndarray
        Similarity from the model frame to the image.
    residual : (N, 2) ndarray
        The landmarks minus the model's instance of `c`, in the model frame.
    """

    c: np.ndarray
    b: np.ndarray
    pose: np.ndarray
    residual: np.ndarray

    def points(self, shape_model: ShapeModel, c: ArrayLike | None = None, pose: ArrayLike | None = None
               ) -> np.ndarray:
        """The landmarks of this face (with other shape coordinates `c` or `pose` if given)."""
        c = self.c if c is None else c
        pose = self.pose if pose is None else as_similarity(pose, "pose")
        return apply_similarity(shape_model.instance(c) + self.residual, pose)


def shape_model_of(model) -> ShapeModel:
    """The shape model of an AAM, an ASM or a ShapeModel."""
    sm = getattr(model, "shape_model", model)
    if not isinstance(sm, ShapeModel):
        raise ParameterTypeError(f"model: expected an AAM, an ASM or a ShapeModel, got {type(model).__name__}")
    return sm


def face_point(model, points: ArrayLike, image: np.ndarray | None = None, *, level: int = -1) -> FacePoint:
    """The point of the space of a face with landmarks `points` (and texture from `image`).

    Parameters
    ----------
    model : AAM, ASM or ShapeModel
    points : (N, 2) array_like
        The fitted landmarks.
    image : ndarray, optional
        The photo, for the texture coordinates (an AAM only); without it ``b`` is empty.

    Raises
    ------
    ShapeError
        When `points` does not have the model's number of landmarks.
    """
    sm = shape_model_of(model)
    points = as_points(points, n_points=sm.n_points, name="points", spread=True)
    if image is not None and hasattr(model, "levels"):
        c, b, pose = model.project(image, points, level=level)
    else:
        (c, pose), b = sm.project(points), np.zeros(0)
    residual = apply_similarity(points, invert_similarity(pose)) - sm.instance(c)
    return FacePoint(c, b, pose, residual)


def _log_polar(pose):
    return np.log(np.hypot(pose[0], pose[1])), np.arctan2(pose[1], pose[0])


def morph_point(start: FacePoint, end: FacePoint, t: float) -> FacePoint:
    """The point a fraction `t` of the way from `start` to `end` (``t = 0``: `start`, 1: `end`)."""
    for name, p in (("start", start), ("end", end)):
        if not isinstance(p, FacePoint):
            raise ParameterTypeError(f"{name}: expected a FacePoint (aam.space.face_point), got {type(p).__name__}")
    if start.c.shape != end.c.shape or start.b.shape != end.b.shape or start.residual.shape != end.residual.shape:
        raise ShapeError(f"start, end: points of different models ({start.c.size} vs {end.c.size} shape, "
                         f"{start.b.size} vs {end.b.size} texture coordinates)")
    t = as_number(t, "t", infinite=False)
    (ls0, a0), (ls1, a1) = _log_polar(start.pose), _log_polar(end.pose)
    turn = (a1 - a0 + np.pi) % (2 * np.pi) - np.pi                   # the shorter way round
    scale, angle = np.exp(ls0 + t * (ls1 - ls0)), a0 + t * turn
    shift = start.pose[2:] + t * (end.pose[2:] - start.pose[2:])
    pose = np.array([scale * np.cos(angle), scale * np.sin(angle), shift[0], shift[1]])
    if t == 0:
        pose = start.pose.copy()
    elif t == 1:
        pose = end.pose.copy()

    def line(u, v):
        return u + t * (v - u)
    return FacePoint(line(start.c, end.c), line(start.b, end.b), pose, line(start.residual, end.residual))


def morph_points(model, start: FacePoint, end: FacePoint, ts: ArrayLike) -> np.ndarray:
    """The landmarks ``(len(ts), N, 2)`` of the morph from `start` to `end` at each fraction of `ts`."""
    sm = shape_model_of(model)
    ts = as_vector(ts, "ts")
    return np.array([morph_point(start, end, t).points(sm) for t in ts])


def into_canvas(image: np.ndarray, points: ArrayLike, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """`image` scaled (aspect kept) and centred on a black canvas of `size` ``(width, height)``, and its
    `points` moved with it: the second photo of a morph laid on the first's canvas."""
    height, width = check_image(image)
    size = as_image_size(size, "size")
    points = as_points(points, name="points")
    if (width, height) == size:
        return image, points
    f = min(size[0] / width, size[1] / height)
    shift = (np.asarray(size, float) - 1 - f * (np.array([width, height], float) - 1)) / 2
    matrix = np.array([[f, 0.0, shift[0]], [0.0, f, shift[1]]])
    moved = cv2.warpAffine(image, matrix, size, flags=cv2.INTER_AREA if f < 1 else cv2.INTER_LINEAR)
    return moved, points * f + shift


def morph_frames(model, image_a: np.ndarray, start: FacePoint, image_b: np.ndarray, end: FacePoint,
                 ts: ArrayLike, *, ring: float = RING) -> list[np.ndarray]:
    """The morph between two photographs: at each fraction of `ts`, both warped to the in-between
    landmarks and cross-dissolved (``(1 - t) A + t B``).

    Parameters
    ----------
    model : AAM or ASM
        Gives the shape model and the triangles.
    image_a, image_b : ndarray
        Photos of one size (see :func:`into_canvas`), of the same channels.
    start, end : FacePoint
        Their faces (:func:`face_point`).
    ring : float
        Width of the ring around the two faces (:func:`aam.space.face_ring`); outside it the two
        backgrounds are cross-dissolved unwarped.

    Returns
    -------
    list of ndarray
        One image per fraction, of `image_a`'s dtype.

    Raises
    ------
    ShapeError
        For photos of different sizes.
    ParameterError
        When an in-between face leaves the image or its outline passes the ring (:func:`warp_face`).
    """
    sm = shape_model_of(model)
    if check_image(image_a, "image_a") != check_image(image_b, "image_b") or image_a.ndim != image_b.ndim:
        raise ShapeError(f"image_a, image_b: photos of different sizes ({image_a.shape} and {image_b.shape}); "
                         f"lay the second on the first's canvas with into_canvas")
    triangles = triangles_of(model)
    pa, pb = start.points(sm), end.points(sm)
    shared = face_ring(0.5 * (pa + pb), triangles, ring=ring)
    frames = []
    for t, points in zip(as_vector(ts, "ts"), morph_points(sm, start, end, ts)):
        a = warp_face(image_a, pa, points, triangles, ring=shared).astype(np.float32)
        b = warp_face(image_b, pb, points, triangles, ring=shared).astype(np.float32)
        mix = (1.0 - t) * a + t * b
        frames.append(np.clip(np.round(mix), 0, 255).astype(np.uint8) if image_a.dtype == np.uint8
                      else mix.astype(image_a.dtype))
    return frames


def triangles_of(model) -> np.ndarray:
    """The triangles of an AAM's frames; the Delaunay triangles of the mean shape for other models."""
    levels = getattr(model, "levels", None)
    if levels and hasattr(levels[0], "warp"):
        return levels[0].warp.triangles
    return triangulate(shape_model_of(model).mean)
