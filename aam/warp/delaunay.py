"""The Delaunay triangulation of a shape's points (a model's mean: the triangles of its warp).

OpenCV's incremental Delaunay (``cv2.Subdiv2D``) makes it in about a millisecond, and its triangles
are checked here: they must be a triangulation of the points (``2 n - 2 - h`` triangles for ``h``
points on the hull, every point a vertex) whose every circumcircle has every other point clearly
outside it (by :data:`TIE` of its radius squared). Then the Delaunay triangulation is unique and
these are its triangles, the ones SciPy's Qhull gives. Otherwise (four points nearly on a circle, as
in a mirrored set's symmetric mean; points collinear on the hull) Qhull makes them, as it always did
before: importing ``scipy.spatial`` takes 0.6-0.8 s, a seventh of a training on IMM's 180 images.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import ArrayLike

from ..errors import ShapeError
from ..validation import as_points

__all__ = ["triangulate", "triangle_areas", "TIE"]

#: How far outside every triangle's circumcircle each other point must be (relative to the radius
#: squared) for OpenCV's triangles to be taken: IMM's and LFPW's means are 3e-4 and 4e-3 clear.
TIE = 1e-6
#: Points are scaled into a square this many pixels wide for OpenCV (float32 coordinates) ...
_SPAN = 1024
#: ... inside a square this much wider on each side: its corners are the subdivision's outer vertices,
#: and so far off, the triangles between the points are those of the points alone.
_MARGIN = 100_000
#: Past this many points the check (each point against each circumcircle) is left to Qhull.
_MAX_CHECKED = 1000


def triangulate(points: ArrayLike) -> np.ndarray:
    """Delaunay triangulation of `points`: ``(T, 3)`` int32 vertex indices, every triangle's in the
    same turn (a positive cross product ``(b - a) x (c - a)``, as Qhull gives them).

    >>> triangulate([[0, 0], [2, 0], [0, 1], [2, 1.5]]).shape
    (2, 3)

    Raises
    ------
    ShapeError
        For fewer than 3 points, or points that span no triangle (collinear or coincident).
    """
    points = as_points(points, name="points")
    if len(points) < 3:
        raise ShapeError(f"points: need at least 3 points to triangulate, got {len(points)}")
    unit = points / max(float(np.abs(points).max()), np.finfo(float).tiny)    # within [-1, 1]: no overflow
    triangles = _checked_subdivision(unit)
    if triangles is None:
        import scipy.spatial            # here, not at the top: only where OpenCV's triangles fail the check
        try:
            triangles = scipy.spatial.Delaunay(points).simplices.astype(np.int32)
        except scipy.spatial.QhullError as exc:
            raise ShapeError(f"points: cannot triangulate (collinear or coincident points): {exc}") from None
    return _positive_turn(unit, triangles)


def _checked_subdivision(points: np.ndarray) -> np.ndarray | None:
    """OpenCV's Delaunay triangles of `points` ``(n, 2)``, or None where they fail the module's check."""
    if len(points) > _MAX_CHECKED:
        return None
    low = points.min(axis=0)
    span = float(np.max(points.max(axis=0) - low))
    if not (span > 0 and np.isfinite(_SPAN / span)):
        return None
    scaled = (points - low) * (_SPAN / span)
    single = scaled.astype(np.float32)
    index = {(float(x), float(y)): k for k, (x, y) in enumerate(single)}
    if len(index) < len(points):                                        # two points alike in float32
        return None
    try:
        subdivision = cv2.Subdiv2D((-_MARGIN, -_MARGIN, 2 * _MARGIN + _SPAN, 2 * _MARGIN + _SPAN))
        subdivision.insert([(float(x), float(y)) for x, y in single])
        corners = np.asarray(subdivision.getTriangleList(), np.float32).reshape(-1, 3, 2)
    except cv2.error:                  # (OpenCV refusing the points: Qhull decides)
        return None
    triangles = np.array([[index.get((float(x), float(y)), -1) for x, y in corner] for corner in corners],
                         np.int32).reshape(-1, 3)
    if len(triangles) != 2 * len(points) - 2 - len(cv2.convexHull(single)) or (triangles < 0).any() \
            or len(np.unique(triangles)) != len(points):
        return None
    return triangles if _clearly_delaunay(scaled, triangles) else None


def _clearly_delaunay(points: np.ndarray, triangles: np.ndarray) -> bool:
    """Whether every point not a vertex of a triangle lies outside its circumcircle by :data:`TIE`
    (relative to the radius squared), and no triangle is degenerate."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    d = 2 * (a[:, 0] * (b[:, 1] - c[:, 1]) + b[:, 0] * (c[:, 1] - a[:, 1]) + c[:, 0] * (a[:, 1] - b[:, 1]))
    if not np.all(np.abs(d) > 1e-9 * _SPAN ** 2):
        return False
    sa, sb, sc = (np.einsum("ij,ij->i", p, p) for p in (a, b, c))
    centre = np.stack([sa * (b[:, 1] - c[:, 1]) + sb * (c[:, 1] - a[:, 1]) + sc * (a[:, 1] - b[:, 1]),
                       sa * (c[:, 0] - b[:, 0]) + sb * (a[:, 0] - c[:, 0]) + sc * (b[:, 0] - a[:, 0])], axis=1)
    centre /= d[:, None]
    radius2 = np.einsum("ij,ij->i", a - centre, a - centre)
    clear = ((points[None] - centre[:, None]) ** 2).sum(axis=2) > radius2[:, None] * (1 + TIE)
    clear[np.arange(len(triangles))[:, None], triangles] = True           # (its own vertices lie on it)
    return bool(clear.all())


def triangle_areas(corners: np.ndarray) -> np.ndarray:
    """Signed areas of triangles ``(T, 3, 2)``: positive in the turn :func:`triangulate` gives them.

    >>> triangle_areas(np.array([[[0, 0], [2, 0], [0, 1]], [[0, 0], [0, 1], [2, 0]]], float)).tolist()
    [1.0, -1.0]
    """
    p = corners
    return 0.5 * ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
                  - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1]))


def _positive_turn(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """`triangles` with the last two vertices swapped in each whose area (:func:`triangle_areas`) is negative."""
    clockwise = triangle_areas(points[triangles]) < 0
    triangles = triangles.copy()
    triangles[clockwise, 1:] = triangles[clockwise, :0:-1]
    return triangles
