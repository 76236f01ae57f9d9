"""Rendering an edit into the photograph.

*Geometry only* (:func:`warp_face`): the photo's own pixels move from the fitted shape to the edited
one by a piecewise-affine warp over the model's triangles, extended by a ring of fixed points around
the face (:func:`face_ring`). Between the face's outline and the ring the displacement fades linearly
to zero, so the edit blends into the background with no seam, and every pixel outside the ring is
left exactly as it was. It needs nothing of the model but its triangles, so it works with any model,
IGO ones included.

*Appearance too* (:func:`blend_texture_edit`, intensity models): the change of the model's texture
between two texture coordinates, at the photo's own gain, is drawn onto the shape and added to the
photo under a feathered mask: the photo keeps its detail (what the model does not explain) and takes
the edit.

Examples
--------
>>> points = np.array([[30, 30], [70, 30], [70, 70], [30, 70], [50, 50]], float)
>>> triangles = [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]
>>> image = np.tile(np.arange(100, dtype=np.uint8), (100, 1))
>>> moved = points + [[0, 0], [0, 0], [0, 0], [0, 0], [4, 0]]      # the centre 4 px to the right
>>> out = warp_face(image, points, moved, triangles, ring=0.5)
>>> int(out[50, 54]), int(image[50, 50])                          # the centre's pixel moved with it
(50, 50)
>>> bool((out[:, :15] == image[:, :15]).all())                    # outside the ring: untouched
True
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import ArrayLike

from ..errors import ImageError, ParameterError, ShapeError
from ..validation import as_number, as_points, check_image
from ..warp.delaunay import triangle_areas
from ..warp.piecewise_affine import INTERPOLATIONS, check_triangles

__all__ = ["face_ring", "warp_face", "blend_texture_edit", "outline"]

_REMAP_WIDTH = 1024      # pixels laid out as rows of this width for cv2.remap

#: Default width of the ring, as a fraction of the face's radius from its centroid.
RING = 0.5


def outline(triangles: ArrayLike) -> np.ndarray:
    """The vertices of the outer boundary of a triangulation, in order around it.

    Raises
    ------
    ShapeError
        When the boundary is not one closed loop (a triangulation with holes or in pieces).
    """
    tris = check_triangles(triangles, int(np.max(triangles)) + 1 if np.size(triangles) else 1)
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = unique[counts == 1]
    nxt = {}
    for a, b in boundary:
        nxt.setdefault(int(a), []).append(int(b))
        nxt.setdefault(int(b), []).append(int(a))
    if not nxt or any(len(v) != 2 for v in nxt.values()):
        raise ShapeError("triangles: the outline is not one closed loop (holes or separate pieces)")
    loop, prev = [int(boundary[0, 0])], None
    while True:
        here = loop[-1]
        step = nxt[here][0] if nxt[here][0] != prev else nxt[here][1]
        if step == loop[0]:
            break
        loop.append(step)
        prev = here
        if len(loop) > len(nxt):
            break
    if len(loop) != len(nxt):
        raise ShapeError("triangles: the outline is not one closed loop (holes or separate pieces)")
    return np.array(loop)


def face_ring(points: ArrayLike, triangles: ArrayLike, *, ring: float = RING) -> tuple[np.ndarray, np.ndarray]:
    """A ring of fixed points around a face and the triangles joining it to the face's outline.

    Each outline vertex ``h`` has its ring point at ``centroid + (1 + ring) (h - centroid)``;
    the band between outline and ring is cut into two triangles per outline edge.

    Parameters
    ----------
    points : (N, 2) array_like
        The face (the fitted shape).
    triangles : (T, 3) array_like of int
        The model's triangulation of the points.
    ring : float
        Width of the ring, a fraction of the outline's distance from the centroid.

    Returns
    -------
    ring_points : (L, 2) ndarray
        One per outline vertex, in the outline's order.
    mesh : (T + 2L, 3) int32 ndarray
        `triangles`, then the band's triangles, indexing ``vstack([points, ring_points])``.
    """
    points = as_points(points, name="points", spread=True)
    tris = check_triangles(triangles, len(points))
    ring = as_number(ring, "ring", 0.0, 10.0, open_minimum=True)
    loop = outline(tris)
    centre = points[loop].mean(axis=0)
    ring_points = centre + (1.0 + ring) * (points[loop] - centre)
    n, k = len(points), len(loop)
    i = np.arange(k)
    j = (i + 1) % k
    band = np.concatenate([np.stack([loop[i], loop[j], n + i], axis=1),
                           np.stack([loop[j], n + j, n + i], axis=1)])
    return ring_points, np.concatenate([tris, band]).astype(np.int32)


def _triangle_maps(src, dst):
    """``(T, 2, 3)`` affine maps taking each triangle of `dst` onto the same triangle of `src`."""
    homogeneous = np.concatenate([dst, np.ones(dst.shape[:2] + (1,))], axis=2)
    return np.linalg.solve(homogeneous, src).transpose(0, 2, 1)


def warp_face(image: np.ndarray, points: ArrayLike, new_points: ArrayLike, triangles: ArrayLike, *,
              ring: float | tuple = RING, interpolation: int = cv2.INTER_LINEAR) -> np.ndarray:
    """Move the photo's own pixels from the face at `points` to `new_points`.

    Parameters
    ----------
    image : ndarray
        As OpenCV loads it (gray or BGR, uint8 or float); not modified.
    points : (N, 2) array_like
        Where the face is (the fitted landmarks).
    new_points : (N, 2) array_like
        Where it should be (the edited shape); every point on the image.
    triangles : (T, 3) array_like of int
        The model's triangulation (``model.levels[0].warp.triangles``).
    ring : float or (ring_points, mesh)
        Width of the ring around the face (:func:`face_ring`), or a ring made by it (to share one
        ring between several warps, as a morph does).
    interpolation : int
        A ``cv2.remap`` interpolation.

    Returns
    -------
    ndarray
        A new image of `image`'s shape and dtype: inside the ring the warped photo, outside it
        exactly `image`.

    Raises
    ------
    ShapeError
        For point sets of other sizes than each other or the triangles.
    ParameterError
        When a new point leaves the image, or an outline point moves past the ring (the band would
        fold: use a wider `ring`). The model's own triangles may turn over (thin ones at a mouth
        that opens); the others are drawn over them.
    """
    height, width = check_image(image)
    if image.ndim == 3 and image.shape[2] > 4:
        raise ImageError(f"image: at most 4 channels, got {image.shape[2]}")
    if isinstance(interpolation, (bool, np.bool_)) or interpolation not in INTERPOLATIONS:
        raise ParameterError(f"interpolation: expected a cv2.INTER_* of cv2.remap, got {interpolation!r}")
    points = as_points(points, name="points", spread=True)
    new_points = as_points(new_points, n_points=len(points), name="new_points")
    tris = check_triangles(triangles, len(points))
    outside = ((new_points < 0) | (new_points > [width - 1, height - 1])).any(axis=1)
    if outside.any():
        k = int(np.flatnonzero(outside)[0])
        raise ParameterError(f"new_points: point {k} at ({new_points[k, 0]:.1f}, {new_points[k, 1]:.1f}) lies "
                             f"outside the {width} x {height} image; the edit would leave the image")
    if isinstance(ring, tuple):
        ring_points, mesh = as_points(ring[0], name="ring points"), check_triangles(
            ring[1], len(points) + len(ring[0]), "ring mesh")
    else:
        ring_points, mesh = face_ring(points, tris, ring=ring)
    src = np.vstack([points, ring_points])[mesh]
    dst = np.vstack([new_points, ring_points])[mesh]
    a_src, a_dst = triangle_areas(src), triangle_areas(dst)
    tiny = 1e-6 * np.abs(a_src).mean()        # turned over; collapsed ones (a closed mouth's) are not
    folded = (a_src * a_dst < 0) & (np.abs(a_src) > tiny) & (np.abs(a_dst) > tiny)
    if folded[len(tris):].any():
        raise ParameterError("new_points: the edit moves the face's outline past its ring (the mesh would fold); "
                             "use a wider ring or a smaller edit")
    corners = np.vstack([new_points, ring_points])
    x0, y0 = np.maximum(np.floor(corners.min(axis=0)).astype(int), 0)
    x1, y1 = np.minimum(np.ceil(corners.max(axis=0)).astype(int), [width - 1, height - 1])
    out = np.array(image, copy=True)
    if x1 < x0 or y1 < y0:
        return out
    labels = np.zeros((y1 - y0 + 1, x1 - x0 + 1), dtype=np.uint16)
    shift = 8
    fixed = np.round((dst - [x0, y0]) * (1 << shift)).astype(np.int32)
    # the collapsed triangles cover nothing; the model's triangles the edit turns over (thin ones at
    # the mouth, between an open and a closed one) are drawn first, so that the others cover them
    drawn = np.abs(a_dst) > 1e-9
    order = np.flatnonzero(drawn)
    for t in order[np.argsort(~folded[order], kind="stable")]:
        cv2.fillConvexPoly(labels, fixed[t], int(t) + 1, lineType=cv2.LINE_8, shift=shift)
    ys, xs = np.nonzero(labels)
    affines = np.zeros((len(mesh), 2, 3))
    affines[drawn] = _triangle_maps(src[drawn], dst[drawn])
    a = affines[labels[ys, xs].astype(np.int64) - 1]                                 # (n, 2, 3)
    px, py = xs + float(x0), ys + float(y0)
    n = len(px)
    rows = -(-n // _REMAP_WIDTH)
    maps = np.zeros((rows * _REMAP_WIDTH, 2), np.float32)
    maps[:n, 0] = a[:, 0, 0] * px + a[:, 0, 1] * py + a[:, 0, 2]
    maps[:n, 1] = a[:, 1, 0] * px + a[:, 1, 1] * py + a[:, 1, 2]
    try:
        values = cv2.remap(image, maps.reshape(rows, _REMAP_WIDTH, 2), None, interpolation,
                           borderMode=cv2.BORDER_REFLECT_101)
    except cv2.error as exc:
        raise ImageError(f"image: cannot be warped (dtype {image.dtype}, shape {image.shape}): "
                         f"{str(exc).strip().splitlines()[-1]}") from None
    out[ys + y0, xs + x0] = values.reshape((rows * _REMAP_WIDTH,) + image.shape[2:])[:n]
    return out


def blend_texture_edit(model, image: np.ndarray, points: ArrayLike, b_from: ArrayLike, b_to: ArrayLike, *,
                       level: int = -1, feather: float = 0.08) -> np.ndarray:
    """Add the change of the model's texture from `b_from` to `b_to` to the face at `points`.

    The change is taken at the photo's own gain (the photometric fit of its texture), drawn onto
    `points` by the level's piecewise-affine warp, and added under a mask that rises from 0 at the
    face's outline to 1 at `feather` face sizes inside it.

    Parameters
    ----------
    model : AAM
        An intensity model (``features="intensity"``).
    image : ndarray
        The photo (gray or BGR); each channel gets the same gray change.
    points : (N, 2) array_like
        The face in `image` (after any geometry edit).
    b_from, b_to : array_like
        Texture coordinates (sigma units) of `level` before and after the edit.
    feather : float
        Width of the mask's ramp, a fraction of the face size.

    Returns
    -------
    ndarray
        A new image of `image`'s shape and dtype.

    Raises
    ------
    ParameterError
        For a model on another feature than intensities (its textures are not gray levels).
    """
    if getattr(model, "features", None) != "intensity":
        raise ParameterError(f"model: an appearance edit needs an intensity model (features='intensity'), got "
                             f"{getattr(model, 'kind', type(model).__name__)} features="
                             f"{getattr(model, 'features', None)!r}; edit the shape only")
    height, width = check_image(image)
    feather = as_number(feather, "feather", 0.0, 1.0, open_minimum=True)
    points = as_points(points, n_points=model.n_points, name="points", spread=True)
    lv = model.levels[level]
    raw = model.sample(image, points, level=level)
    _, (gain, _) = lv.texture.project(raw, return_photometric=True)
    delta = gain * (lv.texture.instance(b_to) - lv.texture.instance(b_from))
    change, painted = lv.warp.render(delta.astype(np.float32), points, image_size=(width, height))
    out = np.array(image, copy=True)
    ys, xs = np.nonzero(painted)
    if not len(ys):
        return out
    box = np.s_[ys.min():ys.max() + 1, xs.min():xs.max() + 1]            # only the face's box is touched
    size = float(np.mean(points.max(axis=0) - points.min(axis=0)))
    ramp = cv2.distanceTransform(np.pad(painted[box], 1).astype(np.uint8), cv2.DIST_L2, 3)[1:-1, 1:-1]
    weight = np.clip(ramp / max(feather * size, 1.0), 0.0, 1.0).astype(np.float32) * change[box]
    if image.ndim == 3:
        weight = weight[..., None]
    region = out[box].astype(np.float32) + weight
    if np.issubdtype(image.dtype, np.integer):
        info = np.iinfo(image.dtype)
        region = np.clip(np.round(region), info.min, info.max)
    out[box] = region.astype(image.dtype)
    return out
