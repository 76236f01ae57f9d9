"""Loading a model file: an AAM or an ASM, whichever the file holds.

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
"""

from __future__ import annotations

import os

from .asm import ASM
from .errors import ModelFileError
from .model import AAM
from .model_file import read_model_file

__all__ = ["load_model", "MODEL_CLASSES"]

#: The class of each kind of model a model file can hold.
MODEL_CLASSES = {AAM.kind: AAM, ASM.kind: ASM}


def load_model(path: str | os.PathLike) -> AAM | ASM:
    """Load a model written by ``save``: an :class:`~aam.AAM` or an :class:`~aam.ASM`.

    Raises
    ------
    ModelFileError
        When the file is missing, truncated, of another format version,
        holds pickled objects, is of an unknown kind or is inconsistent.
    """
    meta, arrays = read_model_file(path)
    kind = meta.get("kind")
    if kind not in MODEL_CLASSES:
        raise ModelFileError(f"{path}: unknown model kind {kind!r}")
    return MODEL_CLASSES[kind].from_model_file(os.fspath(path), meta, arrays)
