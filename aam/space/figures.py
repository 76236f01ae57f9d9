"""Pictures of moves in the space: rows of photos (a morph strip, an edit before and after, an expression
transfer) and the identity and expression modes swept side by side.

Figures are composed with OpenCV (BGR uint8 tiles, labelled) and written as PNG or JPEG.

Examples
--------
>>> row = tile_row([np.zeros((50, 40)), np.full((60, 60, 3), 200, np.uint8)], ["a", "b"], height=64)
>>> row.shape, row.dtype
((64, 121, 3), dtype('uint8'))
"""

from __future__ import annotations

import os

import cv2
import numpy as np

from ..drawing import draw_label, draw_landmarks, to_bgr8
from ..errors import AAMError, ParameterError
from ..outputs import output_file
from ..validation import as_count, as_number
from .identity import IdentityModel
from .directions import mode_direction
from .edit import edit_photo
from .morph import face_point, into_canvas, morph_frames, shape_model_of

__all__ = ["tile_row", "write_rows", "sweep_rows", "sweep_figure", "morph_figure", "edit_figure"]

_GAP = 6


def tile_row(images, labels=None, *, height: int = 200) -> np.ndarray:
    """Images (any size, gray or BGR) scaled to `height` and laid side by side, each with its label."""
    height = as_count(height, "height", 16, 4000)
    tiles = []
    for i, image in enumerate(images):
        tile = to_bgr8(image)
        width = max(1, round(tile.shape[1] * height / tile.shape[0]))
        tile = cv2.resize(tile, (width, height), interpolation=cv2.INTER_AREA)
        if labels is not None and labels[i]:
            draw_label(tile, str(labels[i]))
        tiles.append(tile)
        tiles.append(np.full((height, _GAP, 3), 255, np.uint8))
    if not tiles:
        raise ParameterError("images: none to lay out")
    return np.hstack(tiles[:-1])


def write_rows(path: str | os.PathLike, rows) -> str:
    """Write rows (from :func:`tile_row`) one above the other, on white, to `path` (PNG or JPEG)."""
    path = output_file(path, name="path", extensions=(".png", ".jpg", ".jpeg"))
    width = max(r.shape[1] for r in rows)
    padded = []
    for r in rows:
        padded.append(np.pad(r, ((0, _GAP), (0, width - r.shape[1]), (0, 0)), constant_values=255))
    if not cv2.imwrite(path, np.vstack(padded)[:-_GAP]):
        raise AAMError(f"{path}: OpenCV could not write the figure")
    return path


def _render(model, identity: IdentityModel, x):
    """A picture of coordinates `x`: synthesised by an intensity AAM when `x` holds its texture
    coordinates too, else the shape drawn."""
    sm = shape_model_of(model)
    c = x[: sm.n_modes]
    levels = getattr(model, "levels", None)
    if levels and getattr(model, "features", None) == "intensity" and len(x) == sm.n_modes + levels[-1].texture.n_modes:
        picture, _ = model.synthesize(c, x[sm.n_modes:])
        return picture
    pose, (width, height) = model.default_pose() if hasattr(model, "default_pose") else (
        np.array([150.0, 0, 100, 110]), (200, 220))
    canvas = np.full((height, width, 3), 255, np.uint8)
    return draw_landmarks(canvas, sm.instance(c, pose), sm.contours, (40, 40, 40))


def sweep_rows(model, identity: IdentityModel, *, kind: str = "identity", n_modes: int = 3, sigma: float = 2.0,
               height: int = 160) -> list[np.ndarray]:
    """One row per mode of the identity (or expression, ``kind="expression"``) basis: the mean face
    with that coordinate at ``-sigma, 0, +sigma``."""
    if not isinstance(identity, IdentityModel):
        raise ParameterError(f"identity: expected an aam.space.IdentityModel, got {type(identity).__name__}")
    if kind not in ("identity", "expression"):
        raise ParameterError(f"kind: expected 'identity' or 'expression', got {kind!r}")
    sigma = as_number(sigma, "sigma", 0.0, 10.0, open_minimum=True)
    count = identity.n_identity if kind == "identity" else identity.n_expression
    rows = []
    for k in range(min(as_count(n_modes, "n_modes", 1), count)):
        images, labels = [], []
        for s in (-sigma, 0.0, sigma):
            v = np.zeros(count)
            v[k] = s
            x = identity.compose(alpha=v) if kind == "identity" else identity.compose(beta=v)
            images.append(_render(model, identity, x))
            labels.append(f"{kind} {k + 1}: {s:+g} sd")
        rows.append(tile_row(images, labels, height=height))
    return rows


def sweep_figure(model, identity: IdentityModel, path: str | os.PathLike, *, n_modes: int = 3,
                 sigma: float = 2.0) -> str:
    """Identity modes (left) and expression modes (right) swept over ``-sigma .. +sigma``; the path."""
    left = sweep_rows(model, identity, kind="identity", n_modes=n_modes, sigma=sigma)
    right = sweep_rows(model, identity, kind="expression", n_modes=n_modes, sigma=sigma)
    rows = []
    for i in range(max(len(left), len(right))):
        parts = [r[i] if i < len(r) else np.full_like(r[0], 255) for r in (left, right)]
        rows.append(np.hstack([parts[0], np.full((parts[0].shape[0], 4 * _GAP, 3), 255, np.uint8), parts[1]]))
    return write_rows(path, rows)


def morph_figure(model, image_a, points_a, image_b, points_b, path: str | os.PathLike, *, n_frames: int = 6) -> str:
    """A strip of the morph between two landmarked photos (:func:`aam.space.morph_frames`); the path."""
    n_frames = as_count(n_frames, "n_frames", 2, 50)
    height, width = image_a.shape[:2]
    image_b, points_b = into_canvas(image_b, points_b, (width, height))
    ts = np.linspace(0.0, 1.0, n_frames)
    frames = morph_frames(model, image_a, face_point(model, points_a, image_a), image_b,
                          face_point(model, points_b, image_b), ts)
    return write_rows(path, [tile_row(frames, [f"t = {t:.2f}" for t in ts])])


def edit_figure(model, image, points, path: str | os.PathLike, *, mode: int = 0, steps: float = 2.0) -> str:
    """A landmarked photo before and after moving `steps` sigmas along shape mode `mode` (0-based)."""
    face = face_point(model, points, image)
    c, _ = mode_direction(model, mode).apply(face.c, face.b, steps)
    edited, _ = edit_photo(model, image, face, c=c)
    return write_rows(path, [tile_row([image, edited], ["photo", f"shape mode {mode + 1}: {steps:+g} sd"])])
