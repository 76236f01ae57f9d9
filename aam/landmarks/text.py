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

from ..errors import LandmarkFileError
from ..files import check_path, read_text_file, short_repr, write_atomic
from ..limits import MAX_NUMBER_DIGITS

__all__ = ["FLOAT_RE", "INT_RE", "format_float", "parse_float", "parse_int",
           "read_lines", "read_text", "write_text_atomic"]


# ---------------------------------------------------------------------------
# text files

def read_text(path: str | os.PathLike) -> str:
    """The text of a UTF-8 file (a BOM is dropped).

    Raises
    ------
    LandmarkFileError
        For a missing file, a folder, a FIFO, a device or anything else that is not a regular
        file, a file of more than ``MAX_TEXT_BYTES``, an unreadable file, or bytes that are not
        UTF-8 text (naming the line).
    ParameterTypeError
        When `path` is not a file name.
    """
    path = check_path(path)
    return read_text_file(path, kind="a landmark file",
                          error=lambda message, line=None: LandmarkFileError(path, message, line))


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

    The text goes to a temporary file in the same folder, is flushed to the disk, and then
    replaces `path` in one step (`aam.files.write_atomic`): a reader sees the old file or the
    new one, never a mix.  On any failure the temporary file is removed and `path` is left
    as it was.
    """
    data = text.encode("utf-8")
    write_atomic(path, lambda f: f.write(data))


# ---------------------------------------------------------------------------
# numbers: decimal text <-> float64, with an exact +-1

#: A number as the landmark formats write it (no ``nan`` / ``inf``; ASCII digits only).
FLOAT_RE = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?P<exp>[eE][+-]?\d+)?\Z", re.ASCII)
#: An integer, optionally signed (ASCII digits only).
INT_RE = re.compile(r"[+-]?\d+\Z", re.ASCII)

_NONFINITE = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}
# Exponents of this many digits or more put any number of MAX_NUMBER_DIGITS digits at 0 or
# beyond float64 (10 ** -(10 ** 6) is far below the smallest float64, 10 ** (10 ** 6) far above).
_FAR_EXPONENT_DIGITS = 6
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
        When `token` is not a number (ASCII digits only), is ``nan`` / ``inf``, is written
        with more than ``MAX_NUMBER_DIGITS`` characters, or is beyond the float64 range
        (after the shift).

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
    _check_length(path, token, line, what)
    match = FLOAT_RE.match(token)
    if match is None:
        if token.lower() in _NONFINITE:
            raise LandmarkFileError(path, f"{what} {token!r} is not finite", line)
        raise LandmarkFileError(path, f"{what} {token!r} is not a number", line)
    if not shift:
        value = float(token)
    elif match["exp"] is not None and len(match["exp"][1:].lstrip("+-").lstrip("0")) > _FAR_EXPONENT_DIGITS:
        # 10 ** (a million or more): Decimal refuses such exponents; the value is 0, or too small
        # to change the shift, or beyond float64 (the mantissa has at most MAX_NUMBER_DIGITS digits)
        zero = token[:match.start("exp")].strip("+-.0") == ""
        value = float(shift) if zero or match["exp"][1] == "-" else math.inf
    else:
        shifted = _exact_add(decimal.Decimal(token), decimal.Decimal(shift))
        value = float(shifted) if shifted is not None else math.inf
    if not math.isfinite(value):
        raise LandmarkFileError(path, f"{what} {token!r} is beyond the float64 range", line)
    return value


def parse_int(path: str | os.PathLike, token: str, line: int, *, what: str) -> int:
    """The integer written as `token` on `line` of `path`, or `LandmarkFileError` naming `what`
    (also for more than ``MAX_NUMBER_DIGITS`` characters)."""
    _check_length(path, token, line, what)
    if INT_RE.match(token) is None:
        raise LandmarkFileError(path, f"{what} {token!r} is not an integer", line)
    return int(token)


def _check_length(path, token, line, what):
    """Refuse a number written with more than MAX_NUMBER_DIGITS characters."""
    if len(token) > MAX_NUMBER_DIGITS:
        raise LandmarkFileError(path, f"{what} {short_repr(token)} has {len(token)} characters, more than "
                                      f"{MAX_NUMBER_DIGITS} digits (MAX_NUMBER_DIGITS)", line)


def format_float(value: float, *, shift: int = 0) -> str:
    """Decimal text of ``value + shift``, exact, so that `parse_float` with ``-shift`` gives `value` back.

    Examples
    --------
    >>> format_float(9.5, shift=1), format_float(0.1, shift=1)
    ('10.5', '1.1')
    """
    return format(_exact_add(decimal.Decimal(repr(float(value))), decimal.Decimal(shift)), "f")
