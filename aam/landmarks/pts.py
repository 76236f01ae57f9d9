"""IBUG / 300-W / Cootes ``.pts`` files.

::

    version: 1
    n_points: 68
    {
    x y
    ...
    }

Coordinates in the file are 1-based, as 300-W publishes them (and menpo
reads them): 1 is subtracted on read and added on write, in exact decimal
arithmetic, so a round trip gives back the same float64 values.
"""

from __future__ import annotations

import os

import numpy as np
from numpy.typing import ArrayLike

from ..errors import LandmarkFileError
from ..files import check_path, short_repr
from ..limits import MAX_NUMBER_DIGITS, MAX_POINTS
from ..validation import as_points
from .text import FLOAT_RE, INT_RE, format_float, parse_float, read_lines, write_text_atomic

__all__ = ["read_pts", "write_pts"]


def read_pts(path: str | os.PathLike) -> np.ndarray:
    """Read an IBUG / 300-W ``.pts`` file.

    The file is 1-based, as 300-W publishes it; 1 is subtracted from every
    coordinate (exactly, in decimal arithmetic) so the result is 0-based.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    points : (N, 2) float64 ndarray
        ``(x, y)`` 0-based pixel coordinates.

    Raises
    ------
    LandmarkFileError
        Naming the file and line: missing file (or not a regular file, or past
        ``MAX_TEXT_BYTES``), missing or malformed header, truncated file, point
        count disagreeing with ``n_points`` or past ``MAX_POINTS``, a line that
        is not two finite numbers.

    Examples
    --------
    >>> path = "data/synthetic/train/face_0000.pts"
    >>> open(path).read().splitlines()[3]           # the first point, 1-based
    '60.77708339691162 125.28875160217285'
    >>> points = read_pts(path)
    >>> points.shape, points[0].tolist()
    ((68, 2), [59.77708339691162, 124.28875160217285])
    """
    path = check_path(path)
    lines = read_lines(path)
    if not any(s.strip() for s in lines):
        raise LandmarkFileError(path, "empty file (expected 'version: 1', 'n_points: N', '{')", 1)
    brace, n_points, n_line = _read_header(path, lines)
    tokens = _read_point_lines(path, lines, brace, n_points, n_line)
    out = np.empty((n_points, 2), dtype=np.float64)
    for k, (tx, ty, line) in enumerate(tokens):
        out[k, 0] = parse_float(path, tx, line, what="coordinate", shift=-1)
        out[k, 1] = parse_float(path, ty, line, what="coordinate", shift=-1)
    return out


def _read_header(path, lines):
    """``(index of the '{' line, n_points, 1-based line of n_points)`` from the header."""
    header = {}
    brace = None
    for i, raw in enumerate(lines):
        s = raw.strip()
        if not s:
            continue
        if s == "{":
            brace = i
            break
        key, sep, value = s.partition(":")
        key = key.strip().lower()
        if not sep or not key or " " in key:
            raise LandmarkFileError(
                path, f"malformed header line {s[:40]!r}: expected 'key: value' or '{{'", i + 1)
        if key in header:
            raise LandmarkFileError(path, f"header key {short_repr(key)} given twice", i + 1)
        header[key] = (value.strip(), i + 1)
    if brace is None:
        raise LandmarkFileError(path, "no '{' opening the point list (truncated or not a .pts file)",
                                len(lines))
    if "version" in header:
        text, line = header["version"]
        if not (len(text) <= MAX_NUMBER_DIGITS and FLOAT_RE.match(text) and float(text) == 1.0):
            raise LandmarkFileError(path, f"unsupported version {short_repr(text)} (only version 1 is known)", line)
    if "n_points" not in header:
        raise LandmarkFileError(path, "header has no 'n_points: N' line before '{'", brace + 1)
    text, n_line = header["n_points"]
    if len(text) > MAX_NUMBER_DIGITS or INT_RE.match(text) is None or int(text) < 0:
        raise LandmarkFileError(path, f"n_points {short_repr(text)} is not a non-negative integer", n_line)
    if int(text) > MAX_POINTS:
        raise LandmarkFileError(path, f"n_points {text} is more than {MAX_POINTS} points (MAX_POINTS)", n_line)
    return brace, int(text), n_line


def _read_point_lines(path, lines, brace, n_points, n_line):
    """The ``(x text, y text, 1-based line)`` of each point between ``{`` and ``}``."""
    tokens = []
    close = None
    for i in range(brace + 1, len(lines)):
        s = lines[i].strip()
        if not s:
            continue
        if s == "}":
            close = i
            break
        parts = s.split(None, 2)             # at most 3: a hostile line may hold millions
        if len(parts) != 2:
            got = len(parts) if len(parts) < 3 else len(s.split()) if len(s) < 10_000 else "many more"
            raise LandmarkFileError(path, f"expected 2 values 'x y', got {got}", i + 1)
        if len(tokens) == n_points:
            raise LandmarkFileError(
                path, f"more point lines than n_points: {n_points} (line {n_line})", i + 1)
        tokens.append((parts[0], parts[1], i + 1))
    if close is None:
        raise LandmarkFileError(
            path, f"file ends before the closing '}}' after {len(tokens)} of {n_points} points (truncated?)",
            len(lines))
    if len(tokens) < n_points:
        raise LandmarkFileError(
            path, f"only {len(tokens)} point lines, but n_points is {n_points} (line {n_line})", close + 1)
    for i in range(close + 1, len(lines)):
        if lines[i].strip():
            raise LandmarkFileError(path, "unexpected text after the closing '}'", i + 1)
    return tokens


def write_pts(path: str | os.PathLike, points: ArrayLike) -> None:
    """Write points as a 1-based IBUG ``.pts`` file, atomically.

    1 is added to every coordinate in decimal arithmetic, so `read_pts`
    gives back exactly the same float64 values (``-0.0`` reads as ``0.0``).

    Parameters
    ----------
    path : str or path-like
    points : (N, 2) array_like
        ``(x, y)`` 0-based pixel coordinates.

    Raises
    ------
    ShapeError
        For points that are not a finite ``(N, 2)`` array (the file is not touched).

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = os.path.join(tmp, "a.pts")
    ...     write_pts(path, [[0.0, 0.0], [9.5, 19.0]])
    ...     print(open(path).read(), end="")
    ...     read_pts(path)
    version: 1
    n_points: 2
    {
    1.0 1.0
    10.5 20.0
    }
    array([[ 0. ,  0. ],
           [ 9.5, 19. ]])
    """
    pts = as_points(points, name="points")
    body = "".join(f"{format_float(x, shift=1)} {format_float(y, shift=1)}\n" for x, y in pts.tolist())
    write_text_atomic(path, f"version: 1\nn_points: {len(pts)}\n{{\n{body}}}\n")
