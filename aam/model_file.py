"""The model file: one ``.npz`` of plain arrays plus a JSON metadata string.

Written with ``allow_pickle=False`` and read the same way, so loading a file
never executes code. The metadata names the kind of model and the format
version; a file of another version, a truncated file, or one holding pickled
objects is refused with a :class:`~aam.errors.ModelFileError`.

Reading checks each limit before what it bounds is read or allocated: the file
is a regular file of at most ``MAX_MODEL_FILE_BYTES``, the zip directory
declares at most `MAX_MODEL_MEMBERS` members, every member is a plainly named,
unencrypted, deflated ``.npy`` whose header declares a plain dtype, at most
``MAX_ARRAY_VALUES`` values and exactly the bytes the member holds (no more
than its compressed size can inflate to), all of them together at most
`MAX_INFLATION` times the file's size (or `MAX_INFLATION_FLOOR`, for small
files) and at most `MAX_MODEL_DATA_BYTES`; the metadata is one JSON string, parsed with bounded
nesting (`aam.jsonfile`).

Examples
--------
>>> import os, tempfile
>>> with tempfile.TemporaryDirectory() as folder:
...     path = os.path.join(folder, "m.npz")
...     write_model_file(path, "AAM", {"n_points": 3}, {"mean": np.zeros((3, 2))})
...     meta, arrays = read_model_file(path, kind="AAM")
>>> meta["kind"], meta["version"], meta["n_points"], arrays["mean"].shape
('AAM', 1, 3, (3, 2))
"""

from __future__ import annotations

import json
import math
import os
import re
import struct
import zipfile
import zlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.lib import format as npy_format
from numpy.typing import ArrayLike

from .errors import ModelFileError, ParameterError, ParameterTypeError
from .files import check_path, open_regular_file, short_repr, write_atomic
from .jsonfile import parse_json
from .limits import MAX_ARRAY_VALUES, MAX_MODEL_FILE_BYTES

__all__ = ["FORMAT_VERSION", "MAX_MODEL_MEMBERS", "MAX_MODEL_DATA_BYTES", "MAX_INFLATION", "MAX_INFLATION_FLOOR",
           "write_model_file", "read_model_file"]

FORMAT = "aam-model"
FORMAT_VERSION = 1
_META_KEY = "__meta__"

#: Arrays (zip members) of a model file: a model of MAX_LEVELS levels holds about a dozen per
#: level (aam/limits.py has no such limit). Its central directory may be 1 KiB per member.
MAX_MODEL_MEMBERS = 1000
#: Bytes of all the arrays of a model file together, inflated (8 GiB): float data deflates
#: little, so four times MAX_MODEL_FILE_BYTES is room for any model and the bound on a zip bomb.
MAX_MODEL_DATA_BYTES = 4 * MAX_MODEL_FILE_BYTES
#: Bytes of array data per byte of the file, beyond MAX_INFLATION_FLOOR: model data (floats)
#: deflates little -- the models trained here inflate 1.1 to 1.4 times -- zeros 1000 times.
MAX_INFLATION = 64
#: Bytes of array data any model file may inflate to, whatever its size (256 MiB).
MAX_INFLATION_FLOOR = 2 ** 28
# deflate gives at most 1032 bytes per compressed byte: a member declaring more lies.
_DEFLATE_RATIO = 1032
# A member: a plain name (no folders, no '..' path), then .npy.
_MEMBER_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.\-]*\.npy\Z", re.ASCII)
# A kind of model is a short name ("AAM", "ASM").
_MAX_KIND_CHARS = 100
# numpy dtype kinds of the arrays a model file holds: numbers and strings, never objects.
_ARRAY_KINDS = "biufcSU"


def write_model_file(path: str | os.PathLike, kind: str, meta: Mapping[str, Any],
                     arrays: Mapping[str, ArrayLike]) -> None:
    """Write `arrays` and JSON-serialisable `meta` atomically to `path`.

    The file gets the permissions the umask gives any new file (`aam.files.write_atomic`).

    Parameters
    ----------
    path : str or path-like
        The ``.npz`` file; replaced only once the new one is complete.
    kind : str
        The kind of model (``"AAM"``, ``"ASM"``), checked on reading.
    meta : mapping
        JSON-serialisable metadata, stored with the format and its version.
    arrays : mapping of str to array_like
        Plain arrays of numbers or strings, named with letters, digits, ``_ . -``.

    Raises
    ------
    ParameterTypeError
        For an object or structured array, or metadata JSON cannot hold.
    ParameterError
        For an array name `read_model_file` would refuse, or an array of more than
        ``MAX_ARRAY_VALUES`` values (also a `ParameterTypeError` for a `path` that is not a
        file name).
    """
    path = check_path(path)
    if not isinstance(meta, Mapping):
        raise ParameterTypeError(f"meta: expected a mapping, got {type(meta).__name__}")
    header = {"format": FORMAT, "version": FORMAT_VERSION, "kind": kind, **meta}
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    for key, value in payload.items():
        if value.dtype == object:
            raise ParameterTypeError(f"array {key!r} has dtype object; model files hold plain arrays only")
        if value.dtype.names is not None or value.dtype.kind not in _ARRAY_KINDS:
            raise ParameterTypeError(f"array {key!r} has dtype {value.dtype}; model files hold numbers and strings only")
        if not isinstance(key, str) or not _MEMBER_NAME.match(f"{key}.npy"):
            raise ParameterError(f"array name {key!r}: model files name arrays with letters, digits, '_', '.' and '-'")
        if value.size > MAX_ARRAY_VALUES:
            raise ParameterError(f"array {key!r} has {value.size} values, more than {MAX_ARRAY_VALUES} (MAX_ARRAY_VALUES)")
    try:
        payload[_META_KEY] = np.array(json.dumps(header))
    except (TypeError, ValueError) as exc:
        raise ParameterTypeError(f"meta: not JSON-serialisable ({exc})") from None
    # stored, not deflated: model arrays are floats that deflate by 7%, and inflating them is a fifth of a load
    write_atomic(path, lambda f: np.savez(f, **payload))


def read_model_file(path: str | os.PathLike, *,
                    kind: str | Sequence[str] | None = None) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a model file; return ``(meta, arrays)``.

    Every limit is checked before what it bounds is read: the file's size
    (``MAX_MODEL_FILE_BYTES``), its number of members (``MAX_MODEL_MEMBERS``), and each
    array's declared values (``MAX_ARRAY_VALUES``) and bytes, also against what its
    compressed size can give, and all arrays' bytes together against `MAX_INFLATION` times
    the file's size (at least `MAX_INFLATION_FLOOR`, at most `MAX_MODEL_DATA_BYTES`).

    Parameters
    ----------
    path : str or path-like
    kind : str or sequence of str, optional
        Accepted kinds of model; any if omitted.

    Raises
    ------
    ModelFileError
        Naming `path`: missing, not a regular file, not a model file, truncated, past a
        limit, pickled content or dtypes other than numbers and strings, odd, duplicate,
        encrypted or unusually compressed members, metadata that is not a JSON string
        (or nested past ``MAX_JSON_DEPTH``), another format version, or a kind not accepted.
    ParameterTypeError
        When `path` is not a file name or `kind` is not a str or sequence of str.
    """
    path = check_path(path)
    kinds = _accepted_kinds(kind)
    with open_regular_file(path, max_bytes=MAX_MODEL_FILE_BYTES, limit="MAX_MODEL_FILE_BYTES", kind="a model file",
                           error=lambda message, line=None: ModelFileError(f"{path}: {message}"),
                           missing="no such model file") as f:
        arrays = _read_arrays(path, f)
    meta = _read_meta(path, arrays)
    if kinds is not None and meta["kind"] not in kinds:
        raise ModelFileError(f"{path}: holds a {short_repr(meta['kind'])} model, expected {' or '.join(kinds)}")
    return meta, arrays


def _accepted_kinds(kind):
    """`read_model_file`'s `kind` as a tuple of names (None for any)."""
    if kind is None:
        return None
    kinds = (kind,) if isinstance(kind, str) else tuple(kind) if isinstance(kind, Sequence) else None
    if kinds is None or not all(isinstance(k, str) for k in kinds):
        raise ParameterTypeError(f"kind: expected a model kind (str) or a sequence of them, got {short_repr(kind)}")
    return kinds


def _read_arrays(path, f):
    """Every array of the open model file `f`, each checked from its header before it is read."""
    try:
        size = _check_directory(path, f)
        if MAX_INFLATION * size < min(MAX_MODEL_DATA_BYTES, MAX_INFLATION_FLOOR):
            most, limit = min(MAX_MODEL_DATA_BYTES, MAX_INFLATION_FLOOR), "MAX_INFLATION_FLOOR"
        elif MAX_INFLATION * size < MAX_MODEL_DATA_BYTES:
            most, limit = MAX_INFLATION * size, f"MAX_INFLATION = {MAX_INFLATION} times the file's {size} bytes"
        else:
            most, limit = MAX_MODEL_DATA_BYTES, "MAX_MODEL_DATA_BYTES"
        with zipfile.ZipFile(f) as archive:
            members, total = [], 0
            for info in archive.infolist():
                key, nbytes = _check_member(path, archive, info)
                if any(key == k for k, _ in members):
                    raise ModelFileError(f"{path}: holds two arrays named {key!r} (a damaged or forged file)")
                total += nbytes
                if total > most:
                    raise ModelFileError(f"{path}: its arrays declare more than {most} bytes together ({limit}): "
                                         "a zip bomb, or not a model file")
                members.append((key, info))
            arrays = {}
            for key, info in members:
                with archive.open(info) as member:
                    arrays[key] = npy_format.read_array(member, allow_pickle=False)
    except ModelFileError:
        raise
    except ValueError as exc:
        if "Object arrays cannot be loaded" in str(exc):         # numpy's words for allow_pickle=False
            raise ModelFileError(f"{path}: holds pickled objects; refused (model files hold plain arrays only)") from None
        raise ModelFileError(f"{path}: not a readable model file ({exc})") from None
    except (zipfile.BadZipFile, EOFError, OSError, KeyError, struct.error, zlib.error) as exc:
        raise ModelFileError(f"{path}: not a model file, or truncated ({type(exc).__name__}: {exc})") from None
    return arrays


def _check_directory(path, f):
    """The size of the file `f`, after refusing a zip whose end record declares more members,
    or a bigger central directory, than MAX_MODEL_MEMBERS allows (zipfile would build an object
    for each one)."""
    size = f.seek(0, os.SEEK_END)
    f.seek(max(size - 22 - 65535, 0))
    tail = f.read()
    at = tail.rfind(b"PK\x05\x06")
    if at < 0 or len(tail) - at < 22:
        return size                                       # not a zip: zipfile says so
    entries, directory = struct.unpack_from("<HI", tail, at + 10)
    locator = at - 20
    if (entries == 0xFFFF or directory == 0xFFFFFFFF) and locator >= 0 and tail[locator:locator + 4] == b"PK\x06\x07":
        f.seek(struct.unpack_from("<Q", tail, locator + 8)[0])      # the zip64 end record
        record = f.read(56)
        if record[:4] == b"PK\x06\x06" and len(record) == 56:
            entries, directory = struct.unpack_from("<QQ", record, 32)
    if entries > MAX_MODEL_MEMBERS or directory > MAX_MODEL_MEMBERS * 1024:
        raise ModelFileError(f"{path}: declares {entries} arrays in a {directory}-byte directory, more than "
                             f"{MAX_MODEL_MEMBERS} (MAX_MODEL_MEMBERS)")
    f.seek(0)
    return size


def _check_member(path, archive, info):
    """The array name of a zip member and its data bytes, from its .npy header, or a
    `ModelFileError` for anything a model file does not hold."""
    name = info.filename
    if not _MEMBER_NAME.match(name):
        raise ModelFileError(f"{path}: member {short_repr(name)} is not an array of a model file "
                             "(expected a plain name ending in .npy)")
    key = name[:-4]
    if info.flag_bits & 0x1:
        raise ModelFileError(f"{path}: array {key!r} is encrypted; model files are not")
    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise ModelFileError(f"{path}: array {key!r} uses zip compression method {info.compress_type}; "
                             "model files are deflated (or stored)")
    most = info.compress_size * (_DEFLATE_RATIO if info.compress_type == zipfile.ZIP_DEFLATED else 1) + 1024
    if info.file_size > most:
        raise ModelFileError(f"{path}: array {key!r} declares {info.file_size} bytes from {info.compress_size} "
                             "compressed, more than its compression can give (a zip bomb, or a damaged file)")
    with archive.open(info) as member:
        version = npy_format.read_magic(member)
        if version == (1, 0):
            shape, _, dtype = npy_format.read_array_header_1_0(member)
        elif version == (2, 0):
            shape, _, dtype = npy_format.read_array_header_2_0(member)
        else:
            raise ModelFileError(f"{path}: array {key!r} is in .npy format {version}; model files use 1.0 or 2.0")
        header = member.tell()
    if dtype.hasobject:
        raise ModelFileError(f"{path}: holds pickled objects; refused (model files hold plain arrays only)")
    if dtype.names is not None or dtype.subdtype is not None or dtype.kind not in _ARRAY_KINDS:
        raise ModelFileError(f"{path}: array {key!r} has dtype {short_repr(dtype)}; model files hold numbers and "
                             "strings only")
    if any(n < 0 for n in shape):
        raise ModelFileError(f"{path}: array {key!r} declares a negative shape {shape}")
    values = math.prod(shape)
    if values > MAX_ARRAY_VALUES:
        raise ModelFileError(f"{path}: array {key!r} declares {values} values (shape {short_repr(shape)}), more "
                             f"than {MAX_ARRAY_VALUES} (MAX_ARRAY_VALUES)")
    nbytes = values * dtype.itemsize
    if header + nbytes != info.file_size:
        raise ModelFileError(f"{path}: array {key!r} declares {nbytes} bytes of data, but its member holds "
                             f"{info.file_size - header} (truncated or damaged)")
    return key, nbytes


def _read_meta(path, arrays):
    """The metadata of a model file's `arrays` (removed from them), checked to be ours."""
    raw = arrays.pop(_META_KEY, None)
    if raw is None:
        raise ModelFileError(f"{path}: no metadata; not an aam model file")
    if raw.dtype.kind != "U" or raw.ndim != 0:
        raise ModelFileError(f"{path}: metadata is not a JSON string (an array of dtype {raw.dtype} and shape "
                             f"{raw.shape}); not an aam model file")
    meta = parse_json(raw.item(), lambda message, line=None: ModelFileError(f"{path}: metadata is {message}"))
    big = _integer_beyond_64_bits(meta)
    if big is not None:
        raise ModelFileError(f"{path}: metadata holds the integer {short_repr(big)}, beyond 64 bits (no count or "
                             "size of a model is)")
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else None
        raise ModelFileError(f"{path}: not an aam model file (format {short_repr(found)})")
    version = meta.get("version")
    if isinstance(version, bool) or version != FORMAT_VERSION:
        raise ModelFileError(f"{path}: model file format version {short_repr(version)}; this aam reads version "
                             f"{FORMAT_VERSION} only (re-train the model or use a matching aam)")
    kind = meta.get("kind")
    if not isinstance(kind, str) or not 0 < len(kind) <= _MAX_KIND_CHARS:
        raise ModelFileError(f"{path}: not an aam model file (its kind {short_repr(kind)} is not a name)")
    return meta


def _integer_beyond_64_bits(value):
    """The first integer in a JSON value outside the int64 range (a float64 cannot even hold
    some of them: OverflowError in every float()), or None. Iterative: the value is at most
    MAX_JSON_DEPTH deep, but needs no recursion."""
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, dict):
            stack.extend(v.values())
        elif isinstance(v, list):
            stack.extend(v)
        elif isinstance(v, int) and not isinstance(v, bool) and not -2 ** 63 <= v < 2 ** 63:
            return v
    return None
