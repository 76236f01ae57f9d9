"""Exceptions raised by `aam`: one family, rooted in :class:`AAMError`.

Every exception the library raises derives from :class:`AAMError`, and
also from the builtin a caller would expect for its cause (``ValueError``
for bad values, ``TypeError`` for wrong types, ``IndexError`` for an index
out of range), so ``except ValueError`` keeps working. Each message names
the file or argument at fault.

Examples
--------
>>> import aam
>>> try:
...     aam.read_pts("no/such/file.pts")
... except aam.AAMError as exc:
...     print(type(exc).__name__, "-", exc)
LandmarkFileError - no/such/file.pts: no such file
"""

from __future__ import annotations

import os

__all__ = [
    "AAMError",
    "ParameterError",
    "ParameterTypeError",
    "ParameterIndexError",
    "LandmarkFileError",
    "DatasetError",
    "ImageError",
    "VideoError",
    "ShapeError",
    "ModelFileError",
    "FitError",
    "SyntheticError",
    "one_line",
]


class AAMError(Exception):
    """Base class of every exception raised by `aam`."""


class ParameterError(AAMError, ValueError):
    """An argument has a value the function cannot use (the message names the argument)."""


class ParameterTypeError(ParameterError, TypeError):
    """An argument is of the wrong type (also a ``TypeError``)."""


class ParameterIndexError(ParameterError, IndexError):
    """An index or a selection is out of range (also an ``IndexError``)."""


class LandmarkFileError(AAMError, ValueError):
    """A landmark file (.pts, .asf, .ljson) is missing, malformed or inconsistent.

    Parameters
    ----------
    path : str or path-like
        The file at fault.
    message : str
        What is wrong.
    line : int, optional
        1-based line number of the problem, when it has one.
    """

    def __init__(self, path: str | os.PathLike, message: str, line: int | None = None):
        self.path = str(path)
        self.line = line
        self.reason = message
        where = f"{self.path}, line {line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


class DatasetError(AAMError, ValueError):
    """A dataset folder has one or more bad files; ``problems`` lists them all."""

    def __init__(self, folder: str | os.PathLike, problems):
        self.folder = str(folder)
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(
            f"{self.folder}: {len(self.problems)} problem(s) in the dataset:\n{lines}"
        )


class ImageError(AAMError, ValueError):
    """An image is unreadable, empty or of an unsupported type."""


class VideoError(ImageError):
    """A video source cannot be opened, read or written (the message names it)."""


class ShapeError(AAMError, ValueError):
    """A point set has the wrong shape, non-finite values or is degenerate."""


class ModelFileError(AAMError, ValueError):
    """A model file is truncated, of another format version, or not ours."""


class FitError(AAMError):
    """A fit could not be carried out (bad start, diverged beyond recovery)."""


class SyntheticError(ParameterError):
    """A bad argument to a function of `aam.synthetic` (the message names it)."""


def one_line(exc: BaseException) -> str:
    """The message of `exc` on one line, as the commands print it (a dataset's first few problems,
    an OSError's file and reason).

    Examples
    --------
    >>> one_line(DatasetError("faces", ["a.pts: no such file", "b.pts:\\n  bad line"]))
    'faces: 2 problem(s) in the dataset: a.pts: no such file; b.pts: bad line'
    >>> one_line(FileNotFoundError(2, "No such file or directory", "x.jpg"))
    'x.jpg: No such file or directory'
    """
    if isinstance(exc, DatasetError):
        shown = "; ".join(" ".join(str(p).split()) for p in exc.problems[:3])
        more = f"; and {len(exc.problems) - 3} more" if len(exc.problems) > 3 else ""
        return f"{exc.folder}: {len(exc.problems)} problem(s) in the dataset: {shown}{more}"
    if isinstance(exc, OSError) and exc.strerror:
        return f"{exc.filename}: {exc.strerror}" if exc.filename else exc.strerror
    return " ".join(str(exc).split())
