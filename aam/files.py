"""Files the library reads and writes: regular files of bounded size only, replaced atomically.

`open_regular_file` (and `read_file`, `read_text_file` on top of it) opens a path without
blocking and refuses, before reading a byte, anything but a regular file -- a folder, a FIFO
that would wait for a writer for ever, a device such as ``/dev/zero`` that never ends -- and a
file bigger than the limit it is given, naming that limit.  Every refusal is built by the
caller's `error` factory, so each reader raises its own error class (`LandmarkFileError`,
`ImageError`, `ModelFileError`, ...) with a message naming the file; `short_repr` puts what
was read into such a message in a bounded length.

`write_atomic` writes a new file under a temporary name in the same folder and renames it
over the target in one step, with the permissions the umask gives any new file.

Examples
--------
>>> import os, tempfile
>>> from aam.errors import AAMError
>>> error = lambda message, line=None: AAMError(message)
>>> tmp = tempfile.mkdtemp()
>>> path = os.path.join(tmp, "a.txt")
>>> write_atomic(path, lambda f: f.write(b"hello\\n"))
>>> read_file(path, max_bytes=100, limit="MAX_TEXT_BYTES", kind="a text file", error=error)
b'hello\\n'
>>> read_file(path, max_bytes=3, limit="MAX_TEXT_BYTES", kind="a text file", error=error)
Traceback (most recent call last):
...
aam.errors.AAMError: is 6 bytes, more than the 3 a text file may have (MAX_TEXT_BYTES)
>>> read_file(tmp, max_bytes=100, limit="MAX_TEXT_BYTES", kind="a text file", error=error)
Traceback (most recent call last):
...
aam.errors.AAMError: is a folder, not a text file
>>> read_file("/dev/zero", max_bytes=100, limit="MAX_TEXT_BYTES", kind="a text file", error=error)
Traceback (most recent call last):
...
aam.errors.AAMError: is a character device, not a text file (only regular files are read)
>>> import shutil; shutil.rmtree(tmp)
"""

from __future__ import annotations

import contextlib
import io
import os
import reprlib
import stat
from collections.abc import Callable, Iterator
from typing import Any, BinaryIO

from .errors import AAMError, ParameterTypeError
from .limits import MAX_TEXT_BYTES

__all__ = ["ErrorFactory", "check_path", "open_regular_file", "read_file", "read_text_file", "short_repr",
           "write_atomic"]

#: Builds the exception a reader raises: ``error(message, line)`` (`line` 1-based, or None).
ErrorFactory = Callable[..., AAMError]

# O_NONBLOCK: opening a FIFO must not wait for a writer (it is refused right after, by fstat).
_OPEN_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) \
    | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)

_SHORT = reprlib.Repr()
_SHORT.maxstring = _SHORT.maxother = 60
_SHORT.maxlist = _SHORT.maxdict = _SHORT.maxtuple = _SHORT.maxset = 6
_SHORT.maxlevel = 3

_NOT_REGULAR = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
                (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))


def short_repr(value: Any) -> str:
    """A repr of `value` (a token or a JSON value read from a file) short enough for a message:
    long strings and lists are cut with ``...``.

    Examples
    --------
    >>> short_repr("x" * 1000)
    "'xxxxxxxxxxxxxxxxxxxxxxxxxx...xxxxxxxxxxxxxxxxxxxxxxxxxxxx'"
    >>> short_repr(list(range(100)))
    '[0, 1, 2, 3, 4, 5, ...]'
    """
    return _SHORT.repr(value)


def check_path(path: str | os.PathLike, name: str = "path") -> str | bytes:
    """`path` as ``os.fspath`` gives it, or `ParameterTypeError` naming `name`.

    Examples
    --------
    >>> check_path(12)
    Traceback (most recent call last):
    ...
    aam.errors.ParameterTypeError: path: expected a file name (str or path-like), got int
    """
    try:
        return os.fspath(path)
    except TypeError:
        raise ParameterTypeError(f"{name}: expected a file name (str or path-like), "
                                 f"got {type(path).__name__}") from None


@contextlib.contextmanager
def open_regular_file(path: str | os.PathLike, *, max_bytes: int, limit: str, kind: str,
                      error: ErrorFactory, missing: str = "no such file") -> Iterator[BinaryIO]:
    """Open `path` for reading in binary, once it is known to be a regular file of at most `max_bytes`.

    Parameters
    ----------
    path : str or path-like
    max_bytes : int
        The largest file accepted.
    limit : str
        The name of that limit (``"MAX_TEXT_BYTES"``), for the message.
    kind : str
        What the file should be, with its article (``"a landmark file"``), for the messages.
    error : callable
        ``error(message)`` builds the exception raised; the message does not repeat the path.
    missing : str
        The message for a file that does not exist.

    Raises
    ------
    The exception `error` builds, for a missing file, a folder, a FIFO, a device or a socket,
    a file past `max_bytes`, or one that cannot be opened (permissions, a symlink loop, a NUL
    byte in the name).
    """
    try:
        fd = os.open(path, _OPEN_FLAGS)
    except FileNotFoundError:
        raise error(missing) from None
    except IsADirectoryError:
        raise error(f"is a folder, not {kind}") from None
    except OSError as exc:
        raise error(f"cannot be read ({exc.strerror or exc})") from None
    except ValueError:                            # a NUL byte in the name
        raise error("cannot be read (the file name holds a NUL byte)") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise error(f"is a folder, not {kind}")
        if not stat.S_ISREG(info.st_mode):
            what = next((w for test, w in _NOT_REGULAR if test(info.st_mode)), "not a regular file")
            raise error(f"is {what}, not {kind} (only regular files are read)")
        if info.st_size > max_bytes:
            raise error(f"is {info.st_size} bytes, more than the {max_bytes} {kind} may have ({limit})")
        f = io.open(fd, "rb", closefd=True)
    except BaseException:
        os.close(fd)
        raise
    with f:
        yield f


def read_file(path: str | os.PathLike, *, max_bytes: int, limit: str, kind: str, error: ErrorFactory,
              missing: str = "no such file") -> bytes:
    """The bytes of the regular file `path`, of at most `max_bytes` (see `open_regular_file`).

    A file that grows past its size while it is read (or whose size the system does not tell,
    as for ``/proc``) is read on only up to the limit.
    """
    with open_regular_file(path, max_bytes=max_bytes, limit=limit, kind=kind, error=error, missing=missing) as f:
        try:
            size = os.fstat(f.fileno()).st_size
            data = f.read(size + 1)
            if len(data) > size:                      # it grew, or told no size: read on, to the limit
                parts, total = [data], len(data)
                while total <= max_bytes and (chunk := f.read(2 ** 20)):
                    parts.append(chunk)
                    total += len(chunk)
                data = b"".join(parts)
        except OSError as exc:
            raise error(f"cannot be read ({exc.strerror or exc})") from None
    if len(data) > max_bytes:
        raise error(f"is more than the {max_bytes} bytes {kind} may have ({limit})")
    return data


def read_text_file(path: str | os.PathLike, *, kind: str, error: ErrorFactory, missing: str = "no such file",
                   max_bytes: int = MAX_TEXT_BYTES, limit: str = "MAX_TEXT_BYTES") -> str:
    """The text of a UTF-8 file (a BOM is dropped), refusing bytes that are not text.

    Raises
    ------
    The exception ``error(message, line)`` builds: as `read_file`, and for bytes that are not
    UTF-8 or a NUL byte, naming the 1-based line.
    """
    data = read_file(path, max_bytes=max_bytes, limit=limit, kind=kind, error=error, missing=missing)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error("not a text file (invalid UTF-8)", data.count(b"\n", 0, exc.start) + 1) from None
    nul = text.find("\x00")
    if nul >= 0:
        raise error("not a text file (contains NUL bytes)", text.count("\n", 0, nul) + 1)
    return text


def file_identity(path: str | os.PathLike) -> tuple:
    """What tells a file from any other and from its earlier contents: ``(real path, size, modification
    time in ns, inode)``; two equal identities are, but for a rewrite of the same size within the
    clock's tick, the same bytes.

    >>> import tempfile
    >>> with tempfile.NamedTemporaryFile() as f:
    ...     before = file_identity(f.name)
    ...     _ = f.write(b"x"); f.flush()
    ...     before == file_identity(f.name), before[0] == os.path.realpath(f.name)
    (False, True)
    """
    info = os.stat(path)
    return os.path.realpath(path), info.st_size, info.st_mtime_ns, info.st_ino


def write_atomic(path: str | os.PathLike, write: Callable[[BinaryIO], object]) -> None:
    """Write a file at `path` with ``write(f)``, atomically.

    `write` writes to a binary file open on a temporary name in the folder of `path`; the
    file is flushed to the disk and then replaces `path` in one step (``os.replace``): a reader
    sees the old file or the new one, never a mix.  The new file has the permissions the umask
    gives any new file, as ``open(path, "w")`` would.  On any failure the temporary file is
    removed and `path` is left as it was.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(folder, f".{os.path.basename(path)}.{os.urandom(6).hex()}.tmp")
    # os.open with mode 0o666 lets the umask decide the permissions, as open() would.
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
