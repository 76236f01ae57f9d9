"""menpo's ``.ljson`` landmark files (JSON, versions 1, 2 and 3).

menpo stores image points as ``(y, x)`` -- its first axis is the image row
-- and 0-based; they are swapped to ``(x, y)`` on read and back on write.
Version 2 (written here) holds one point list and its edges::

    {"version": 2, "labels": [], "landmarks": {"points": [[y, x], ...], "connectivity": [[i, j], ...]}}

Version 3 holds named groups of such lists, version 1 a list of labelled groups.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..errors import LandmarkFileError, ParameterTypeError, ShapeError
from ..files import check_path, short_repr
from ..jsonfile import parse_json
from ..limits import MAX_POINTS
from ..validation import as_points
from .contours import contours_to_edges, looks_like_contours, validate_contours
from .text import read_text, write_text_atomic

__all__ = ["read_ljson", "write_ljson"]


def read_ljson(path: str | os.PathLike, *, group: str | None = None,
               return_connectivity: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Read a menpo ``.ljson`` landmark file (versions 1, 2 and 3).

    menpo stores image points as ``(y, x)`` -- its first axis is the image
    row -- and 0-based; they are swapped here to ``(x, y)``.

    Parameters
    ----------
    path : str or path-like
    group : str, optional
        Version 3 only: the landmark group to read (default: the first).
    return_connectivity : bool
        Also return the ``(M, 2)`` int array of edges.

    Returns
    -------
    points : (N, 2) float64 ndarray
    edges : (M, 2) int ndarray
        Only when `return_connectivity` is true.

    Raises
    ------
    LandmarkFileError
        For invalid JSON (with its line), JSON nested deeper than
        ``MAX_JSON_DEPTH`` or numbers longer than ``MAX_NUMBER_DIGITS``, an
        unknown version, a missing key, null (missing), non-finite or
        non-number points, more than ``MAX_POINTS`` points, edges that are
        not integer pairs of point indices; a missing file, one that is not a
        regular file or one past ``MAX_TEXT_BYTES``.
    ParameterTypeError
        For a `group` that is not a string.

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = os.path.join(tmp, "a.ljson")
    ...     with open(path, "w") as f:
    ...         _ = f.write('{"version": 2, "landmarks": {"points": [[10, 20], [30, 40]]}}')
    ...     read_ljson(path)                       # (y, x) in the file
    array([[20., 10.],
           [40., 30.]])
    """
    path = check_path(path)
    if group is not None and not isinstance(group, str):
        raise ParameterTypeError(f"group: expected a group name (str), got {type(group).__name__}")
    doc = parse_json(read_text(path), lambda message, line=None: LandmarkFileError(path, message, line))
    if not isinstance(doc, dict):
        raise LandmarkFileError(path, "not an ljson object (expected {\"version\": ..., ...})")
    version = doc.get("version")
    if isinstance(version, bool) or not isinstance(version, (int, float, type(None))):
        version = short_repr(version)
    try:
        if version == 2 or version == 3:
            points, edges = _read_one_group(path, doc, version, group)
        elif version == 1:
            points, edges = _read_version_1(path, doc)
        else:
            raise LandmarkFileError(path, f"unknown ljson version {version if isinstance(version, str) else short_repr(version)} "
                                          "(expected 1, 2 or 3)")
    except (KeyError, TypeError, AttributeError) as exc:
        key = exc.args[0] if isinstance(exc, KeyError) else exc
        raise LandmarkFileError(path, f"version {version}: missing or malformed entry {short_repr(key)}") from None
    return (points, edges) if return_connectivity else points


def _read_one_group(path, doc, version, group):
    """Points and edges of a version 2 file, or of one group of a version 3 file."""
    if version == 3:
        groups = doc["groups"]
        if not isinstance(groups, dict) or not groups:
            raise LandmarkFileError(path, "version 3: 'groups' is not a non-empty object")
        if group is None:
            group = next(iter(groups))
        if group not in groups:
            raise LandmarkFileError(path, f"no landmark group {short_repr(group)} (has {short_repr(sorted(groups))})")
        body, where = groups[group]["landmarks"], f"group {group!r}"
    else:
        body, where = doc["landmarks"], "landmarks"
    points = _ljson_points(path, body["points"], where)
    return points, _ljson_edges(path, body.get("connectivity"), len(points), where)


def _read_version_1(path, doc):
    """Points and edges of all groups of a version 1 file, one after the other."""
    parts, edge_parts, offset = [], [], 0
    for g in doc["groups"]:
        where = f"group {short_repr(g.get('label', len(parts)))}"
        pts = _ljson_points(path, [lm["point"] for lm in g["landmarks"]], where)
        parts.append(pts)
        edge_parts.append((g.get("connectivity"), offset, where))
        offset += len(pts)
        if offset > MAX_POINTS:
            raise LandmarkFileError(path, f"{where}: more than {MAX_POINTS} points in all (MAX_POINTS)")
    points = np.concatenate(parts) if parts else np.zeros((0, 2))
    edges = np.concatenate(
        [_ljson_edges(path, raw, offset, where, off) for raw, off, where in edge_parts]
        or [np.zeros((0, 2), dtype=np.int64)])
    return points, edges


def _ljson_points(path, raw, where):
    """menpo ``(y, x)`` point lists -> ``(x, y)`` float64, rejecting null / NaN."""
    if not isinstance(raw, list):
        raise LandmarkFileError(path, f"{where}: expected a list of points")
    if len(raw) > MAX_POINTS:
        raise LandmarkFileError(path, f"{where}: {len(raw)} points, more than {MAX_POINTS} (MAX_POINTS)")
    for k, p in enumerate(raw):
        if not isinstance(p, list) or len(p) != 2:
            raise LandmarkFileError(path, f"{where}: point {k} is not a 2-D point [y, x]: {short_repr(p)}")
        for v in p:
            if v is None:
                raise LandmarkFileError(path, f"{where}: point {k} is null (a missing landmark)")
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise LandmarkFileError(path, f"{where}: point {k} has a non-number {short_repr(v)}")
    try:
        arr = np.array(raw, dtype=np.float64).reshape(-1, 2)
    except OverflowError:                          # an integer beyond float64 (a few hundred digits)
        arr = np.array([[_float_or_inf(v) for v in p] for p in raw], dtype=np.float64).reshape(-1, 2)
    bad = ~np.isfinite(arr).all(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise LandmarkFileError(path, f"{where}: point {k} is not finite ({short_repr(raw[k])})")
    return np.ascontiguousarray(arr[:, ::-1])


def _float_or_inf(v):
    """`v` as a float, infinite when it is an integer beyond the float64 range."""
    try:
        return float(v)
    except OverflowError:
        return np.inf


def _ljson_edges(path, raw, n, where, offset=0):
    """The ``connectivity`` entry as an ``(M, 2)`` int array, checked against `n` points."""
    if raw is None:
        return np.zeros((0, 2), dtype=np.int64)
    try:
        edges = np.array(raw) if isinstance(raw, list) else None
    except ValueError:                                        # ragged
        edges = None
    if edges is None or edges.dtype.kind not in "biuf" or edges.size % 2:   # strings, objects, huge ints
        raise LandmarkFileError(path, f"{where}: connectivity is not a list of [i, j] pairs")
    edges = edges.astype(np.float64).reshape(-1, 2)
    if not np.all(np.isfinite(edges) & (edges == np.round(edges))):
        raise LandmarkFileError(path, f"{where}: connectivity holds non-integers")
    edges = edges + offset
    if edges.size and (edges.min() < 0 or edges.max() >= n):
        raise LandmarkFileError(path, f"{where}: connectivity refers to a point beyond the {n} points")
    return edges.astype(np.int64)


def write_ljson(path: str | os.PathLike, points: ArrayLike, *,
                connectivity: ArrayLike | Sequence | None = None) -> None:
    """Write points as a menpo ``.ljson`` (version 2) file, atomically.

    Points are stored as menpo does, ``(y, x)`` and 0-based; the values are
    written exactly (``repr``), so `read_ljson` gives them back bit for bit.

    Parameters
    ----------
    path : str or path-like
    points : (N, 2) array_like
        ``(x, y)`` 0-based pixel coordinates.
    connectivity : (M, 2) array_like of int, or list of (indices, closed), optional
        Edges between points, or contours (turned into edges with
        `contours_to_edges`).

    Raises
    ------
    ShapeError
        For points that are not a finite ``(N, 2)`` array, or edges that are
        not integer pairs of point indices.

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = os.path.join(tmp, "a.ljson")
    ...     write_ljson(path, [[20.0, 10.0], [40.0, 30.0], [5.0, 50.0]],
    ...                 connectivity=[((0, 1, 2), True)])
    ...     points, edges = read_ljson(path, return_connectivity=True)
    >>> points.tolist(), edges.tolist()
    ([[20.0, 10.0], [40.0, 30.0], [5.0, 50.0]], [[0, 1], [1, 2], [2, 0]])
    """
    pts = as_points(points, name="points")
    body = {"points": pts[:, ::-1].tolist()}
    if connectivity is not None:
        body["connectivity"] = _connectivity_edges(connectivity, len(pts)).tolist()
    doc = {"version": 2, "labels": [], "landmarks": body}
    write_text_atomic(path, json.dumps(doc, indent=1, allow_nan=False) + "\n")


def _connectivity_edges(connectivity, n):
    """`write_ljson`'s connectivity (edges or contours) as a checked ``(M, 2)`` int64 array."""
    if looks_like_contours(connectivity):
        return contours_to_edges(validate_contours(connectivity, n))
    edges = np.asarray(connectivity)
    if edges.size == 0:
        edges = edges.reshape(0, 2)
    if edges.ndim != 2 or edges.shape[1] != 2 or not np.issubdtype(edges.dtype, np.integer):
        raise ShapeError("connectivity: expected an (M, 2) integer array of edges or contours")
    if edges.size and (edges.min() < 0 or edges.max() >= n):
        raise ShapeError(f"connectivity: an edge refers to a point beyond the {n} points")
    return edges.astype(np.int64)
