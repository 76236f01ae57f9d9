"""Contours: the lines drawn through the landmarks.

The models use them for display and for the normals of profile search.  A
contour is an ``(indices, closed)`` tuple: ``indices`` the point indices in
order along the line, ``closed`` whether the last point joins the first.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import ShapeError

__all__ = ["IBUG68_CONTOURS", "Contour", "contours_to_edges", "default_contours",
           "looks_like_contours", "validate_contours"]

#: One contour: point indices in order along it, and whether it is closed.
Contour = tuple[tuple[int, ...], bool]


def _span(start, stop):
    return tuple(range(start, stop + 1))


#: The 68-point 300-W / IBUG markup, 0-based: jaw, brows, nose bridge,
#: lower nose (open); eyes, outer and inner lips (closed).
IBUG68_CONTOURS = [
    (_span(0, 16), False),   # jaw
    (_span(17, 21), False),  # right brow (left in the image)
    (_span(22, 26), False),  # left brow
    (_span(27, 30), False),  # nose bridge
    (_span(31, 35), False),  # lower nose
    (_span(36, 41), True),   # right eye
    (_span(42, 47), True),   # left eye
    (_span(48, 59), True),   # outer lips
    (_span(60, 67), True),   # inner lips
]


def default_contours(n_points: int) -> list[Contour]:
    """Contours to use when a file gives none.

    Parameters
    ----------
    n_points : int
        Number of landmarks.

    Returns
    -------
    list of (tuple of int, bool)
        `IBUG68_CONTOURS` for 68 points, else one open contour ``0 .. N-1``.

    Examples
    --------
    >>> default_contours(4)
    [((0, 1, 2, 3), False)]
    """
    n_points = int(n_points)
    if n_points == 68:
        return list(IBUG68_CONTOURS)
    return [(tuple(range(n_points)), False)] if n_points > 0 else []


def validate_contours(contours: Sequence, n_points: int) -> list[Contour]:
    """Check contours against a point count and return them normalised.

    Parameters
    ----------
    contours : sequence of (sequence of int, bool)
        Each contour's point indices in order, and whether it is closed.
    n_points : int
        Number of landmarks the indices refer to.

    Returns
    -------
    list of (tuple of int, bool)

    Raises
    ------
    ShapeError
        For an index outside ``[0, n_points)``, a repeated index within a
        contour, an empty contour or an entry that is not ``(indices, closed)``.

    Examples
    --------
    >>> validate_contours([([0, 1, 2], 1)], 3)
    [((0, 1, 2), True)]
    """
    out = []
    for k, item in enumerate(contours):
        try:
            indices, closed = item
            idx = np.asarray(indices)
        except (TypeError, ValueError):
            raise ShapeError(f"contours[{k}]: expected an (indices, closed) pair, got {item!r}") from None
        if idx.ndim != 1 or idx.size == 0:
            raise ShapeError(f"contours[{k}]: indices must be a non-empty 1-D sequence")
        if not (np.issubdtype(idx.dtype, np.integer)
                or (np.issubdtype(idx.dtype, np.floating) and np.all(np.isfinite(idx)) and np.all(idx == np.round(idx)))):
            raise ShapeError(f"contours[{k}]: indices must be integers, got {idx.dtype}")
        bad = (idx < 0) | (idx >= n_points)              # before the cast: 1e30 is no int64
        if bad.any():
            raise ShapeError(f"contours[{k}]: index {idx[bad][0]:g} is out of range for {n_points} points")
        idx = idx.astype(np.int64)
        if len(set(idx.tolist())) != idx.size:        # (not np.unique: it imports numpy.ma, 50 ms)
            raise ShapeError(f"contours[{k}]: an index is repeated")
        out.append((tuple(int(i) for i in idx), bool(closed)))
    return out


def contours_to_edges(contours: Sequence) -> np.ndarray:
    """The undirected edges ``(i, j)`` drawn by `contours`, as an ``(M, 2)`` int array.

    A closed contour adds the edge from its last point back to its first.

    Examples
    --------
    >>> contours_to_edges([((0, 1, 2), True)]).tolist()
    [[0, 1], [1, 2], [2, 0]]
    """
    edges = []
    for indices, closed in contours:
        idx = list(indices)
        edges.extend(zip(idx[:-1], idx[1:]))
        if closed and len(idx) > 2:
            edges.append((idx[-1], idx[0]))
    return np.array(edges, dtype=np.int64).reshape(-1, 2)


def looks_like_contours(obj: Any) -> bool:
    """True when `obj` is a list of ``(indices, closed)`` rather than an array of edges.

    What tells them apart is the bool in second place of the first entry.

    Examples
    --------
    >>> looks_like_contours([((0, 1, 2), True)]), looks_like_contours([[0, 1], [1, 2]])
    (True, False)
    """
    if isinstance(obj, np.ndarray) or not isinstance(obj, Sequence) or len(obj) == 0:
        return False
    first = obj[0]
    return (isinstance(first, Sequence) and len(first) == 2
            and isinstance(first[1], (bool, np.bool_))
            and isinstance(first[0], (Sequence, np.ndarray)))
