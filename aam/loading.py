"""Loading a model: a bundled one by name (``"face68"``), or any model file by path.

Bundled models live in ``aam/models/<name>.npz`` inside the package; their
metadata (``model.meta["bundled"]``) says what they were trained on, with
which options and code version, and under which terms.

Examples
--------
>>> import tempfile, os
>>> data = aam.load_dataset("data/synthetic/train")
>>> asm = aam.ASM.train(data.images[:10], data.shapes[:10])
>>> with tempfile.TemporaryDirectory() as folder:
...     asm.save(os.path.join(folder, "model.npz"))
...     loaded = load_model(os.path.join(folder, "model.npz"))
>>> loaded.kind, loaded.n_points
('ASM', 68)
>>> "face68" in bundled_models()
True
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path

from .errors import ModelFileError
from .files import file_identity
from .model_file import read_model_file

__all__ = ["load_model", "bundled_models", "bundled_model_path", "model_class", "MODEL_KINDS", "MODELS_DIR"]

#: The module and class of each kind of model a model file can hold (imported when a file of that kind is read).
MODEL_KINDS = {"AAM": ("aam.model", "AAM"), "ASM": ("aam.asm.model", "ASM")}

#: Where the bundled models are, inside the package.
MODELS_DIR = Path(__file__).resolve().parent / "models"


def bundled_models() -> list[str]:
    """The names of the bundled models (``aam.load_model(name)`` loads one)."""
    return sorted(p.stem for p in MODELS_DIR.glob("*.npz"))


def bundled_model_path(name: str) -> Path | None:
    """The file of the bundled model `name`, or None when `name` is not one."""
    path = MODELS_DIR / f"{name}.npz"
    return path if name in bundled_models() else None


def model_class(kind: str) -> type:
    """The class of models of `kind` (a key of :data:`MODEL_KINDS`)."""
    module, name = MODEL_KINDS[kind]
    return getattr(importlib.import_module(module), name)


def load_model(path: str | os.PathLike):
    """Load a model: a bundled one by name (:func:`bundled_models`), or a file written by ``save``.

    Parameters
    ----------
    path : str or path-like
        A bundled model's name, such as ``"face68"``, or the path of a model
        file (``.npz``): an :class:`~aam.AAM` or an :class:`~aam.ASM`.

    Returns
    -------
    AAM or ASM
        Its ``loaded_from`` the file's :func:`aam.files.file_identity` (as it was before the read).

    Raises
    ------
    ModelFileError
        When `path` is neither a bundled model's name nor a file, or when the
        file is truncated, of another format version, holds pickled objects,
        is of an unknown kind or is inconsistent.
    """
    if isinstance(path, str) and not os.path.exists(path) and bundled_model_path(path) is not None:
        path = bundled_model_path(path)
    elif isinstance(path, str) and not os.path.exists(path) and os.sep not in path and "." not in path:
        names = ", ".join(bundled_models()) or "none"
        raise ModelFileError(f"{path}: no such model file, and not the name of a bundled model ({names})")
    try:
        identity = file_identity(path)                 # (before the read; read_model_file names a bad path)
    except (OSError, TypeError, ValueError):
        identity = None
    meta, arrays = read_model_file(path)
    kind = meta.get("kind")
    if not isinstance(kind, str) or kind not in MODEL_KINDS:
        raise ModelFileError(f"{path}: unknown model kind {kind!r}")
    model = model_class(kind).from_model_file(os.fspath(path), meta, arrays)
    model.loaded_from = identity
    return model
