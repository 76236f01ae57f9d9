"""Output paths, checked before the work that fills them starts.

A command that trains for minutes, or fits a thousand images, and then
finds it cannot write its result has lost the work. :func:`output_file`
and :func:`output_folder` check a target at the start: a folder where a
file is expected (or the reverse), a parent that is a file, a folder that
cannot be created or written in (read-only, or on a read-only disk), an
extension the writer does not know. Missing folders are created, as every
writer of the library does. Each error names the argument and the target,
never a temporary file.

Examples
--------
>>> import os, tempfile
>>> with tempfile.TemporaryDirectory() as folder:
...     target = output_file(os.path.join(folder, "new", "track.csv"), name="--out", extensions=(".csv",))
...     os.path.isdir(os.path.join(folder, "new"))
True
>>> with tempfile.TemporaryDirectory() as folder:
...     output_file(folder, name="--out")
Traceback (most recent call last):
aam.errors.ParameterError: --out ...: is a folder, not a file
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence

from .errors import ParameterError

__all__ = ["output_file", "output_folder"]


def _writable_folder(folder: str, name: str, target: str) -> None:
    """Create `folder` if missing and check a file can be made in it, or raise naming `target`."""
    existing = os.path.abspath(folder)
    while not os.path.lexists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise ParameterError(f"{name} {target}: {existing} is a file, not a folder")
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"{name} {target}: cannot create the folder {folder} "
                             f"({exc.strerror or exc})") from None
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".aam-write-check-")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ParameterError(f"{name} {target}: cannot write in {folder} ({exc.strerror or exc})") from None


def output_folder(path: str | os.PathLike, *, name: str = "path") -> str:
    """Check that files can be written in the folder `path`, creating it if missing; returns `path`.

    Parameters
    ----------
    path : str or path-like
    name : str
        The argument or option, for the error message (``"--out"``, ``"pts_dir"``).

    Raises
    ------
    ParameterError
        `path` is a file, is under a file, or cannot be created or written in.
    """
    path = os.fspath(path)
    if not path:
        raise ParameterError(f"{name}: an empty path")
    if os.path.lexists(path) and not os.path.isdir(path):
        raise ParameterError(f"{name} {path}: is a file, not a folder")
    _writable_folder(path, name, path)
    return path


def output_file(path: str | os.PathLike, *, name: str = "path", extensions: Sequence[str] | None = None) -> str:
    """Check that the file `path` can be written, creating its folder if missing; returns `path`.

    Parameters
    ----------
    path : str or path-like
    name : str
        The argument or option, for the error message (``"--out"``, ``"out_csv"``).
    extensions : sequence of str, optional
        The extensions the writer knows (lower case, with the dot).

    Raises
    ------
    ParameterError
        `path` is a folder, has another extension, is a read-only file, or
        its folder cannot be created or written in.
    """
    path = os.fspath(path)
    if not path:
        raise ParameterError(f"{name}: an empty path")
    if os.path.isdir(path):
        raise ParameterError(f"{name} {path}: is a folder, not a file")
    if extensions is not None:
        ext = os.path.splitext(path)[1].lower()
        if ext not in extensions:
            raise ParameterError(f"{name} {path}: unsupported extension {ext or '(none)'!r} "
                                 f"(expected one of {', '.join(extensions)})")
    _writable_folder(os.path.dirname(os.path.abspath(path)), name, path)
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise ParameterError(f"{name} {path}: the file is read-only")
    return path
