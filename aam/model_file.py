"""The model file: one ``.npz`` of plain arrays plus a JSON metadata string.

Written with ``allow_pickle=False`` and read the same way, so loading a file
never executes code. The metadata names the kind of model and the format
version; a file of another version, a truncated file, or one holding pickled
objects is refused with a :class:`~aam.errors.ModelFileError`.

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

import io
import json
import os
import tempfile
import zipfile
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import ModelFileError, ParameterTypeError

__all__ = ["FORMAT_VERSION", "write_model_file", "read_model_file"]

FORMAT = "aam-model"
FORMAT_VERSION = 1
_META_KEY = "__meta__"


def write_model_file(path: str | os.PathLike, kind: str, meta: Mapping[str, Any],
                     arrays: Mapping[str, ArrayLike]) -> None:
    """Write `arrays` and JSON-serialisable `meta` atomically to `path`.

    Parameters
    ----------
    path : str or path-like
        The ``.npz`` file; replaced only once the new one is complete.
    kind : str
        The kind of model (``"AAM"``, ``"ASM"``), checked on reading.
    meta : mapping
        JSON-serialisable metadata, stored with the format and its version.
    arrays : mapping of str to array_like
        Plain (not object) arrays.

    Raises
    ------
    ParameterTypeError
        For an object array or metadata JSON cannot hold.
    """
    path = os.fspath(path)
    if not isinstance(meta, Mapping):
        raise ParameterTypeError(f"meta: expected a mapping, got {type(meta).__name__}")
    header = {"format": FORMAT, "version": FORMAT_VERSION, "kind": kind, **meta}
    payload = {k: np.asarray(v) for k, v in arrays.items()}
    for key, value in payload.items():
        if value.dtype == object:
            raise ParameterTypeError(f"array {key!r} has dtype object; model files hold plain arrays only")
    try:
        payload[_META_KEY] = np.array(json.dumps(header))
    except (TypeError, ValueError) as exc:
        raise ParameterTypeError(f"meta: not JSON-serialisable ({exc})") from None
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=".tmp-", suffix=".npz")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **payload)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_model_file(path: str | os.PathLike, *,
                    kind: str | Sequence[str] | None = None) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a model file; return ``(meta, arrays)``.

    Parameters
    ----------
    path : str or path-like
    kind : str or sequence of str, optional
        Accepted kinds of model; any if omitted.

    Raises
    ------
    ModelFileError
        Naming `path`: missing, not a model file, truncated, pickled
        content, another format version, or a kind not accepted.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ModelFileError(f"{path}: no such model file")
    try:
        with open(path, "rb") as f:
            data = f.read()
        archive = np.load(io.BytesIO(data), allow_pickle=False)
        arrays = {}
        for key in archive.files:
            arrays[key] = archive[key]
    except ValueError as exc:
        if "pickle" in str(exc).lower():
            raise ModelFileError(f"{path}: holds pickled objects; refused (model files hold plain arrays only)") from None
        raise ModelFileError(f"{path}: not a readable model file ({exc})") from None
    except (zipfile.BadZipFile, EOFError, OSError, KeyError) as exc:
        raise ModelFileError(f"{path}: not a model file, or truncated ({type(exc).__name__}: {exc})") from None
    if _META_KEY not in arrays:
        raise ModelFileError(f"{path}: no metadata; not an aam model file")
    try:
        meta = json.loads(str(arrays.pop(_META_KEY)))
    except (ValueError, TypeError) as exc:
        raise ModelFileError(f"{path}: metadata is not valid JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ModelFileError(f"{path}: not an aam model file (format {meta.get('format') if isinstance(meta, dict) else None!r})")
    version = meta.get("version")
    if version != FORMAT_VERSION:
        raise ModelFileError(f"{path}: model file format version {version!r}; this aam reads version "
                             f"{FORMAT_VERSION} only (re-train the model or use a matching aam)")
    if kind is not None:
        kinds = (kind,) if isinstance(kind, str) else tuple(kind)
        if meta.get("kind") not in kinds:
            raise ModelFileError(f"{path}: holds a {meta.get('kind')!r} model, expected {' or '.join(kinds)}")
    return meta, arrays
