"""IMM / AAM-API ``.asf`` files.

After ``#`` comments, the number of points, then one row per point::

    <path#> <type> <x rel.> <y rel.> <point#> <connects from> <connects to> [<user1> ...]

and last the name of the host image.  Coordinates are relative to the
image: pixel = rel x width (or height).  The path and connectivity columns
are the model's contours; `AsfFile` keeps them all.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ImageError, LandmarkFileError, ShapeError
from ..files import check_path, short_repr
from ..limits import MAX_NUMBER_DIGITS, MAX_POINTS
from ..validation import as_points, read_image
from .contours import Contour, default_contours, validate_contours
from .text import FLOAT_RE, INT_RE, parse_float, parse_int, read_lines, write_text_atomic

__all__ = ["AsfFile", "read_asf", "read_asf_file", "write_asf"]

# Relative coordinates may leave [0, 1] a little (points off the image);
# far outside, the file most likely holds pixels instead.
_ASF_REL_RANGE = (-1.0, 2.0)
# The most columns a point row has (7, and 3 user columns).
_MAX_COLUMNS = 10


@dataclasses.dataclass(eq=False)
class AsfFile:
    """Everything an IMM / AAM-API ``.asf`` file holds.

    Attributes
    ----------
    points_rel : (N, 2) float64 ndarray
        ``(x, y)`` relative to the image width and height.
    path_ids : (N,) int ndarray
        The path (contour) each point belongs to.
    types : (N,) int ndarray
        AAM-API point type bits (IMM uses 0 on closed paths, 4 on open ones).
    connects_from, connects_to : (N,) int ndarray
        The previous and next point along the path (a path end names itself).
    host_image : str or None
        The image file named at the end of the file, as written.
    user : (N, K) float64 ndarray or None
        The optional ``<user1> <user2> <user3>`` columns.
    source : str or None
        The file this was read from; host images resolve relative to it.
    """

    points_rel: np.ndarray
    path_ids: np.ndarray
    types: np.ndarray
    connects_from: np.ndarray
    connects_to: np.ndarray
    host_image: str | None = None
    user: np.ndarray | None = None
    source: str | None = None

    @property
    def n_points(self) -> int:
        """Number of points."""
        return int(self.points_rel.shape[0])

    @property
    def contours(self) -> list[Contour]:
        """The paths as ``(indices, closed)`` tuples, in order of first appearance.

        The points of a path are taken in point order; a path of three or
        more points is closed when its first point connects from its last.
        """
        groups = {}
        for i, pid in enumerate(self.path_ids.tolist()):
            groups.setdefault(pid, []).append(i)
        out = []
        for idx in groups.values():
            closed = len(idx) > 2 and int(self.connects_from[idx[0]]) == idx[-1]
            out.append((tuple(idx), closed))
        return out

    @property
    def host_image_path(self) -> str | None:
        """The host image resolved against the folder of `source`, or None."""
        if self.host_image is None:
            return None
        folder = os.path.dirname(self.source) if self.source else ""
        return os.path.join(folder, self.host_image)

    def points(self, image_size: Sequence[float]) -> np.ndarray:
        """Pixel coordinates for an image of ``image_size = (width, height)``."""
        w, h = _image_size_arg(image_size)
        return self.points_rel * np.array([w, h], dtype=np.float64)


def _image_size_arg(image_size):
    try:
        w, h = (float(v) for v in image_size)
    except (TypeError, ValueError, OverflowError):
        raise ImageError(f"image_size: expected (width, height), got {short_repr(image_size)}") from None
    if not (np.isfinite(w) and np.isfinite(h) and w > 0 and h > 0):
        raise ImageError(f"image_size: width and height must be positive, got {short_repr(image_size)}")
    return w, h


# ---------------------------------------------------------------------------
# reading

def read_asf_file(path: str | os.PathLike) -> AsfFile:
    """Read an IMM / AAM-API ``.asf`` file keeping all its columns.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    AsfFile

    Raises
    ------
    LandmarkFileError
        Naming the file and line: missing point count, fewer or more point
        rows than the count, wrong number of columns, non-numeric or
        non-finite values, point numbers out of order, connections to
        points that do not exist, relative coordinates far outside [0, 1],
        a point count past ``MAX_POINTS``; a missing file, one that is not a
        regular file or one past ``MAX_TEXT_BYTES``.

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = os.path.join(tmp, "a.asf")
    ...     write_asf(path, [[64, 48], [320, 240], [576, 48], [320, 400]], (640, 480),
    ...               host_image="a.jpg", contours=[((0, 1, 2), True)])
    ...     asf = read_asf_file(path)
    >>> asf.n_points, asf.contours, asf.host_image
    (4, [((0, 1, 2), True), ((3,), False)], 'a.jpg')
    >>> asf.points_rel[1].tolist(), asf.points((640, 480))[1].tolist()
    ([0.5, 0.5], [320.0, 240.0])
    """
    path = check_path(path)
    lines = read_lines(path)
    rows, host = _split_asf(path, lines)
    values, ints, user = _parse_point_rows(path, rows)
    return AsfFile(
        points_rel=values,
        path_ids=ints[:, 0].copy(),
        types=ints[:, 1].copy(),
        connects_from=ints[:, 3].copy(),
        connects_to=ints[:, 4].copy(),
        host_image=host,
        user=user,
        source=path,
    )


def _is_asf_row(parts):
    return len(parts) >= 7 and all(FLOAT_RE.match(t) for t in parts[:7])


def _split_asf(path, lines):
    """The point rows ``[(1-based line, columns), ...]`` and the host image name (or None)."""
    content = [(i + 1, s) for i, raw in enumerate(lines)
               if (s := raw.strip()) and not s.startswith("#")]
    if not content:
        raise LandmarkFileError(path, "no point count (empty or not an .asf file)", max(len(lines), 1))
    count_line, s = content[0]
    if len(s) > MAX_NUMBER_DIGITS or INT_RE.match(s) is None or int(s) < 0:
        raise LandmarkFileError(path, f"expected the number of model points, got {s[:40]!r}", count_line)
    n = int(s)
    if n > MAX_POINTS:
        raise LandmarkFileError(path, f"{n} model points, more than {MAX_POINTS} (MAX_POINTS)", count_line)

    body = content[1:]
    rows = []
    for line, r in body[:n]:
        parts = r.split(None, _MAX_COLUMNS)     # one more than a row may have: a hostile line may hold millions
        if FLOAT_RE.match(parts[0]) is None:     # the host image name, or other text
            break
        rows.append((line, parts))
    if len(rows) < n:
        if len(rows) < len(body):
            raise LandmarkFileError(
                path, f"only {len(rows)} point rows before this line, but the point count on "
                      f"line {count_line} is {n}", body[len(rows)][0])
        raise LandmarkFileError(
            path, f"file ends after {len(rows)} of {n} point rows (count on line {count_line}; "
                  "truncated?)", len(lines))

    rest = content[1 + n:]
    host = None
    if rest:
        line, s = rest[0]
        if _is_asf_row(s.split(None, _MAX_COLUMNS)):
            raise LandmarkFileError(
                path, f"more point rows than the point count {n} on line {count_line}", line)
        host = s
        if len(rest) > 1:
            raise LandmarkFileError(path, "unexpected line after the host image name", rest[1][0])
    return rows, host


def _parse_point_rows(path, rows):
    """Relative ``(x, y)``, the five integer columns, and the user columns (or None) of `rows`."""
    n = len(rows)
    n_cols = None
    values = np.empty((n, 2), dtype=np.float64)
    ints = np.empty((n, 5), dtype=np.int64)
    user = []
    for k, (line, parts) in enumerate(rows):
        if not 7 <= len(parts) <= _MAX_COLUMNS:
            got = len(parts) if len(parts) <= _MAX_COLUMNS else f"more than {_MAX_COLUMNS}"
            raise LandmarkFileError(path, f"expected 7 to {_MAX_COLUMNS} columns, got {got}", line)
        if n_cols is None:
            n_cols = len(parts)
        elif len(parts) != n_cols:
            raise LandmarkFileError(path, f"{len(parts)} columns, but the first point row has {n_cols}", line)
        pid = parse_int(path, parts[0], line, what="path number")
        typ = parse_int(path, parts[1], line, what="point type")
        x = parse_float(path, parts[2], line, what="x")
        y = parse_float(path, parts[3], line, what="y")
        num = parse_int(path, parts[4], line, what="point number")
        cf = parse_int(path, parts[5], line, what="'connects from'")
        ct = parse_int(path, parts[6], line, what="'connects to'")
        if num != k:
            raise LandmarkFileError(path, f"point number {num} out of order (expected {k})", line)
        if pid < 0:
            raise LandmarkFileError(path, f"negative path number {pid}", line)
        for what, v in (("path number", pid), ("point type", typ)):
            if not -2 ** 63 <= v < 2 ** 63:                  # the columns are kept as int64
                raise LandmarkFileError(path, f"{what} {v} is beyond 64 bits", line)
        for what, c in (("connects from", cf), ("connects to", ct)):
            if not 0 <= c < n:
                raise LandmarkFileError(path, f"'{what}' {c} is not a point of this file (0..{n - 1})", line)
        lo, hi = _ASF_REL_RANGE
        for what, v in (("x", x), ("y", y)):
            if not lo <= v <= hi:
                raise LandmarkFileError(
                    path, f"relative {what} {v} is far outside [0, 1] (pixels instead of relative "
                          "coordinates?)", line)
        values[k] = x, y
        ints[k] = pid, typ, num, cf, ct
        user.append([parse_float(path, t, line, what="user value") for t in parts[7:]])
    return values, ints, (np.array(user, dtype=np.float64) if n_cols and n_cols > 7 else None)


def read_asf(path: str | os.PathLike, image_size: Sequence[float] | None = None) -> np.ndarray:
    """Read an IMM / AAM-API ``.asf`` file as pixel coordinates.

    Parameters
    ----------
    path : str or path-like
    image_size : (width, height), optional
        Size of the annotated image.  When None, the host image named in the
        file is read (relative to the folder of `path`) to learn it.

    Returns
    -------
    points : (N, 2) float64 ndarray
        ``x = x_rel * width``, ``y = y_rel * height``.

    Raises
    ------
    LandmarkFileError
        For a malformed file (see `read_asf_file`), or when `image_size` is
        None and the host image is not named, missing or unreadable.

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = os.path.join(tmp, "a.asf")
    ...     write_asf(path, [[64.0, 48.0], [320.0, 240.0]], (640, 480))
    ...     read_asf(path, (640, 480))
    array([[ 64.,  48.],
           [320., 240.]])
    """
    asf = read_asf_file(path)
    if image_size is None:
        if asf.host_image is None:
            raise LandmarkFileError(path, "names no host image; pass image_size=(width, height)")
        try:
            image = read_image(asf.host_image_path)
        except ImageError as exc:
            raise LandmarkFileError(path, f"host image {short_repr(asf.host_image)}: {exc}") from None
        image_size = (image.shape[1], image.shape[0])
    return asf.points(image_size)


# ---------------------------------------------------------------------------
# writing

def _asf_columns(contours, n):
    """Path ids, types and connectivity for `contours` covering `n` points."""
    contours = validate_contours(contours, n)
    owner = np.full(n, -1, dtype=np.int64)
    for k, (idx, _) in enumerate(contours):
        if np.any(np.diff(idx) <= 0):
            raise ShapeError(f"contours[{k}]: an .asf path lists its points in point order; "
                             "indices must increase along the contour")
        if np.any(owner[list(idx)] >= 0):
            raise ShapeError(f"contours[{k}]: shares a point with another contour; "
                             "an .asf path holds each point once")
        owner[list(idx)] = k
    # Points on no contour become single-point paths; number paths in the
    # order their first point appears, as a reader will find them.
    paths = [(idx, closed) for idx, closed in contours]
    paths += [((i,), False) for i in np.flatnonzero(owner < 0).tolist()]
    paths.sort(key=lambda p: p[0][0])
    path_ids = np.empty(n, dtype=np.int64)
    types = np.empty(n, dtype=np.int64)
    cf = np.arange(n, dtype=np.int64)
    ct = np.arange(n, dtype=np.int64)
    for pid, (idx, closed) in enumerate(paths):
        idx = np.asarray(idx, dtype=np.int64)
        path_ids[idx] = pid
        types[idx] = 0 if closed else 4
        cf[idx[1:]] = idx[:-1]
        ct[idx[:-1]] = idx[1:]
        if closed and len(idx) > 2:
            cf[idx[0]] = idx[-1]
            ct[idx[-1]] = idx[0]
    return path_ids, types, cf, ct


def write_asf(path: str | os.PathLike, points: ArrayLike, image_size: Sequence[float], *,
              host_image: str | None = None, contours: Sequence | None = None,
              asf: AsfFile | None = None) -> None:
    """Write an IMM / AAM-API ``.asf`` file, atomically.

    Parameters
    ----------
    path : str or path-like
    points : (N, 2) array_like
        ``(x, y)`` pixel coordinates; stored relative to `image_size`.
    image_size : (width, height)
    host_image : str, optional
        Image file name written at the end (default: that of `asf`, if any).
    contours : list of (indices, closed), optional
        Paths to write when `asf` is not given: each contour becomes one
        path (type 0 if closed, 4 if open, as IMM has it), its indices
        increasing; points on no contour become single-point paths.  When
        neither `contours` nor `asf` is given, `default_contours` is used.
    asf : AsfFile, optional
        Keep its path ids, types, connectivity and user columns.

    Notes
    -----
    Relative coordinates are written with ``repr`` (17 significant digits at
    most), so `read_asf` gives back the points to about 1e-16 relative.

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = os.path.join(tmp, "a.asf")
    ...     write_asf(path, [[64.0, 48.0], [320.0, 240.0]], (640, 480), host_image="a.jpg")
    ...     print(open(path).read().split("# model points")[1], end="")
    #
    # format: <path#> <type> <x rel.> <y rel.> <point#> <connects from> <connects to>
    #
    0 	4 	0.1 	0.1 	0 	0 	1
    0 	4 	0.5 	0.5 	1 	0 	1
    <BLANKLINE>
    #
    # host image
    #
    a.jpg
    """
    pts = as_points(points, name="points")
    w, h = _image_size_arg(image_size)
    n = len(pts)
    user = None
    if asf is not None:
        if asf.n_points != n:
            raise ShapeError(f"points: {n} points, but the asf template has {asf.n_points}")
        path_ids, types = asf.path_ids, asf.types
        cf, ct = asf.connects_from, asf.connects_to
        user = asf.user
        if host_image is None:
            host_image = asf.host_image
    else:
        path_ids, types, cf, ct = _asf_columns(
            default_contours(n) if contours is None else contours, n)
    rel = pts / np.array([w, h])
    fmt = "<path#> <type> <x rel.> <y rel.> <point#> <connects from> <connects to>"
    if user is not None and user.shape[1]:
        fmt += "".join(f" <user{k + 1}>" for k in range(user.shape[1]))
    out = [
        "#" * 70, "#", "#    AAM Shape File  -  written by aam.landmarks", "#", "#" * 70, "",
        "#", "# number of model points", "#", str(n), "",
        "#", "# model points", "#", f"# format: {fmt}", "#",
    ]
    for i in range(n):
        row = (f"{int(path_ids[i])} \t{int(types[i])} \t{float(rel[i, 0])!r} \t{float(rel[i, 1])!r}"
               f" \t{i} \t{int(cf[i])} \t{int(ct[i])}")
        if user is not None and user.shape[1]:
            row += "".join(f"\t{float(v)!r}" for v in user[i])
        out.append(row)
    if host_image is not None:
        host_image = str(host_image)
        if not host_image.strip() or "\n" in host_image or "\r" in host_image:
            raise LandmarkFileError(path, f"host_image is not a file name: {host_image!r}")
        out += ["", "#", "# host image", "#", host_image]
    write_text_atomic(path, "\n".join(out) + "\n")
