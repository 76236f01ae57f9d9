"""Text files of landmarks, and the numbers written in them.

`read_text` and `read_lines` give a file's text or a `LandmarkFileError`
naming the file (and, for bad bytes, the 1-based line).  `write_text_atomic`
replaces a file in one step, so no reader ever sees half of it.

`parse_float` reads a number as the formats write it and can shift it by an
exact ``+-1``: the decimal value of the text is shifted in exact decimal
arithmetic and rounded to float64 once, so 1-based ``.pts`` coordinates
become 0-based without a second rounding.  `format_float` is its inverse,
and the round trip is bit for bit.
"""

from __future__ import annotations

import decimal
import math
import os
import re
import secrets

from ..errors import LandmarkFileError

__all__ = ["FLOAT_RE", "INT_RE", "format_float", "parse_float", "parse_int",
           "read_lines", "read_text", "write_text_atomic"]


# ---------------------------------------------------------------------------
# text files

def read_text(path: str | os.PathLike) -> str:
    """The text of a UTF-8 file (a BOM is dropped).

    Raises
    ------
    LandmarkFileError
        For a missing file, a folder, an unreadable file, or bytes that are
        not UTF-8 text (naming the line).
    """
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise LandmarkFileError(path, "no such file") from None
    except IsADirectoryError:
        raise LandmarkFileError(path, "is a folder, not a landmark file") from None
    except OSError as exc:
        raise LandmarkFileError(path, f"cannot be read ({exc.strerror or exc})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise LandmarkFileError(path, "not a text file (invalid UTF-8)", line) from None
    if "\x00" in text:
        raise LandmarkFileError(path, "not a text file (contains NUL bytes)",
                                text[:text.index("\x00")].count("\n") + 1)
    return text


def read_lines(path: str | os.PathLike) -> list[str]:
    """The lines of a text file as an editor numbers them.

    ``\\n``, ``\\r\\n`` and ``\\r`` each end a line; line ``k`` (1-based) is
    ``lines[k - 1]``.  Errors as `read_text`.

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     write_text_atomic(os.path.join(tmp, "a.txt"), "one\\r\\ntwo\\rthree\\n")
    ...     read_lines(os.path.join(tmp, "a.txt"))
    ['one', 'two', 'three']
    """
    lines = read_text(path).replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return lines


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write `text` (UTF-8, ``\\n`` line ends) to `path`, atomically.

    The text goes to a temporary file in the same folder, is flushed to the
    disk, and then replaces `path` in one step (``os.replace``): a reader
    sees the old file or the new one, never a mix.  On any failure the
    temporary file is removed and `path` is left as it was.
    """
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    tmp = os.path.join(folder, f".{os.path.basename(path)}.{secrets.token_hex(6)}.tmp")
    # os.open with mode 0o666 lets the umask decide the permissions, as open() would.
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="\n") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


# ---------------------------------------------------------------------------
# numbers: decimal text <-> float64, with an exact +-1

#: A number as the landmark formats write it (no ``nan`` / ``inf``).
FLOAT_RE = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\Z")
#: An integer, optionally signed.
INT_RE = re.compile(r"[+-]?\d+\Z")

_NONFINITE = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}
# Enough digits for x + 1 to be exact for every float64 repr (about 650 digits).
_EXACT = decimal.Context(prec=1000, Emax=decimal.MAX_EMAX, Emin=decimal.MIN_EMIN,
                         traps=[decimal.Inexact, decimal.InvalidOperation])


def _exact_add(d, k):
    """``d + k`` without rounding (`k` is a Decimal +-1); None when far beyond float64."""
    a = d.adjusted()
    if a > 400:
        return None
    if a < -400:                     # |d| < 1e-400: d + k rounds to k in float64
        return k
    try:
        return _EXACT.add(d, k)
    except decimal.Inexact:          # a written value with more than ~1000 digits
        ctx = _EXACT.copy()
        ctx.prec = max(a, 0) + max(-d.as_tuple().exponent, 0) + 2
        return ctx.add(d, k)


def parse_float(path: str | os.PathLike, token: str, line: int, *, what: str = "value",
                shift: int = 0) -> float:
    """The finite float written as `token` on `line` of `path`, plus `shift`.

    Parameters
    ----------
    path : str or path-like
        The file, for the error message.
    token : str
        The number's text.
    line : int
        Its 1-based line, for the error message.
    what : str
        What the number is, for the error message.
    shift : {0, 1, -1}
        Added in exact decimal arithmetic before the one rounding to float64.

    Raises
    ------
    LandmarkFileError
        When `token` is not a number, is ``nan`` / ``inf``, or is beyond the
        float64 range (after the shift).

    Examples
    --------
    >>> parse_float("a.pts", "1.0000000000000002", 4, shift=-1)
    2e-16
    >>> float("1.0000000000000002") - 1            # float arithmetic rounds twice
    2.220446049250313e-16
    >>> parse_float("a.pts", "nan", 4, what="coordinate")
    Traceback (most recent call last):
    ...
    aam.errors.LandmarkFileError: a.pts, line 4: coordinate 'nan' is not finite
    """
    if FLOAT_RE.match(token) is None:
        if token.lower() in _NONFINITE:
            raise LandmarkFileError(path, f"{what} {token!r} is not finite", line)
        raise LandmarkFileError(path, f"{what} {token!r} is not a number", line)
    if shift:
        shifted = _exact_add(decimal.Decimal(token), decimal.Decimal(shift))
        value = float(shifted) if shifted is not None else math.inf
    else:
        value = float(token)
    if not math.isfinite(value):
        raise LandmarkFileError(path, f"{what} {token!r} is beyond the float64 range", line)
    return value


def parse_int(path: str | os.PathLike, token: str, line: int, *, what: str) -> int:
    """The integer written as `token` on `line` of `path`, or `LandmarkFileError` naming `what`."""
    if INT_RE.match(token) is None:
        raise LandmarkFileError(path, f"{what} {token!r} is not an integer", line)
    return int(token)


def format_float(value: float, *, shift: int = 0) -> str:
    """Decimal text of ``value + shift``, exact, so that `parse_float` with ``-shift`` gives `value` back.

    Examples
    --------
    >>> format_float(9.5, shift=1), format_float(0.1, shift=1)
    ('10.5', '1.1')
    """
    return format(_exact_add(decimal.Decimal(repr(float(value))), decimal.Decimal(shift)), "f")
