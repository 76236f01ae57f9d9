"""JSON as the library reads it: bounded nesting and number length.

Python's parser recurses once per nested array or object (``RecursionError`` for 100,000 of
them) and converts any integer it meets (``ValueError`` past 4,300 digits).  `parse_json`
measures the nesting first, in one linear pass that never recurses, and refuses more than
``MAX_JSON_DEPTH`` levels; it refuses numbers of more than ``MAX_NUMBER_DIGITS`` characters;
everything else is what ``json.loads`` gives (``NaN`` and ``Infinity`` included: each reader
says what it accepts).  `read_json_file` is `parse_json` of a text file read with
`aam.files.read_text_file`.

Examples
--------
>>> from aam.errors import AAMError
>>> error = lambda message, line=None: AAMError(f"line {line}: {message}")
>>> parse_json('{"points": [[1, 2.5]]}', error)
{'points': [[1, 2.5]]}
>>> parse_json("[" * 100_000, error)
Traceback (most recent call last):
...
aam.errors.AAMError: line 1: nested deeper than 64 levels of arrays and objects (MAX_JSON_DEPTH)
"""

from __future__ import annotations

import json
import os
import re
from typing import Any

import numpy as np

from .files import ErrorFactory, read_text_file
from .limits import MAX_JSON_DEPTH, MAX_NUMBER_DIGITS

__all__ = ["parse_json", "read_json_file"]

# A JSON string, closed or not (an unclosed one runs to the end): linear, never backtracks.
_STRING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"?', re.S)
_CHUNK = 2 ** 20
# +1 for [ and {, -1 (255 as int8) for ] and }, 0 for every other byte (or, with _NOT_BRACKETS, dropped)
_BRACKET_STEPS = bytes(1 if b in b"[{" else 255 if b in b"]}" else 0 for b in range(256))
_NOT_BRACKETS = bytes(b for b in range(256) if b not in b"[]{}")

class _LongNumber(Exception):
    """Raised from inside ``json.loads`` by the number hooks (caught in `parse_json`)."""


def _deepest(text):
    """The 1-based line where `text` first nests deeper than MAX_JSON_DEPTH, or None.

    Strings are dropped (brackets in them do not count), then the depth is the running sum of
    +1 for ``[ {`` and -1 for ``] }`` over the brackets alone: no recursion, and little work
    for a valid file. Only past the limit is the pass redone, keeping positions, for the line.
    """
    if text.count("[") + text.count("{") <= MAX_JSON_DEPTH:
        return None
    bare = _STRING.sub("", text) if '"' in text else text
    if _past_limit(bare.encode("utf-8", "surrogatepass").translate(_BRACKET_STEPS, _NOT_BRACKETS)) is None:
        return None
    data = (_STRING.sub(lambda m: " " * len(m.group()), text) if '"' in text else text).encode("utf-8", "surrogatepass")
    return data.count(b"\n", 0, _past_limit(data.translate(_BRACKET_STEPS))) + 1


def _past_limit(steps):
    """The first offset where the running sum of `steps` (bytes read as int8) passes
    MAX_JSON_DEPTH, or None; a chunk at a time, in bounded memory."""
    depth = 0
    for start in range(0, len(steps), _CHUNK):
        running = np.cumsum(np.frombuffer(steps, np.int8, min(_CHUNK, len(steps) - start), start), dtype=np.int32)
        running += depth
        if running.max() > MAX_JSON_DEPTH:
            return start + int(np.argmax(running > MAX_JSON_DEPTH))
        depth = int(running[-1])
    return None


def _has_long_number(text):
    """Whether `text` has a run of digits as long as a number past MAX_NUMBER_DIGITS must have."""
    return _LONG_RUN in text.encode("utf-8", "surrogatepass").translate(_DIGIT_MARKS)


def _number(convert):
    def parse(token):
        if len(token) > MAX_NUMBER_DIGITS:
            raise _LongNumber(token)
        return convert(token)
    return parse


_PARSE_INT, _PARSE_FLOAT = _number(int), _number(float)
# A JSON number of more than MAX_NUMBER_DIGITS characters has a run of more than a third of them
# digits (its integer, fraction or exponent part): without such a run json's own, faster number
# parsing gives the same values, and the hooks are not needed. (bytes.translate and `in` find
# the run ten times faster than a regular expression.)
_DIGIT_MARKS = bytes(49 if 48 <= b <= 57 else 32 for b in range(256))
_LONG_RUN = b"1" * ((MAX_NUMBER_DIGITS - 4) // 3 + 1)


def parse_json(text: str, error: ErrorFactory) -> Any:
    """The value of JSON `text`, with nesting and numbers bounded.

    Parameters
    ----------
    text : str
    error : callable
        ``error(message, line)`` builds the exception raised (`line` 1-based).

    Raises
    ------
    The exception `error` builds: for invalid JSON (``"not valid JSON (<reason>, column
    <c>)"``), nesting deeper than ``MAX_JSON_DEPTH``, or a number of more than
    ``MAX_NUMBER_DIGITS`` characters.
    """
    line = _deepest(text)
    if line is not None:
        raise error(f"nested deeper than {MAX_JSON_DEPTH} levels of arrays and objects (MAX_JSON_DEPTH)", line)
    try:
        if not _has_long_number(text):
            return json.loads(text)
        return json.loads(text, parse_int=_PARSE_INT, parse_float=_PARSE_FLOAT)
    except json.JSONDecodeError as exc:
        raise error(f"not valid JSON ({exc.msg}, column {exc.colno})", exc.lineno) from None
    except _LongNumber as exc:
        token = exc.args[0]
        raise error(f"a number of {len(token)} characters, more than {MAX_NUMBER_DIGITS} digits "
                    "(MAX_NUMBER_DIGITS)", text.count("\n", 0, max(text.find(token), 0)) + 1) from None
    except RecursionError:                   # only if the interpreter's own limit is below MAX_JSON_DEPTH
        raise error(f"nested too deep for this interpreter (MAX_JSON_DEPTH is {MAX_JSON_DEPTH})") from None


def read_json_file(path: str | os.PathLike, *, kind: str, error: ErrorFactory, missing: str = "no such file") -> Any:
    """The JSON value of the UTF-8 text file `path` (`aam.files.read_text_file`, then `parse_json`)."""
    return parse_json(read_text_file(path, kind=kind, error=error, missing=missing), error)
