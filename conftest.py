"""Shared by the tests and the docstring examples (``pytest --doctest-modules aam``)."""

import os
from pathlib import Path

# One BLAS thread: the fits are many small products, which threads only slow
# down on a 2-core machine (set before numpy loads).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

ROOT = Path(__file__).resolve().parent


@pytest.fixture(autouse=True)
def _doctest_setup(request, doctest_namespace):
    """Docstring examples run from the repository root (they name ``data/synthetic``), with
    ``np`` and ``aam`` imported, as a user's session would have them."""
    if request.node.__class__.__name__ != "DoctestItem":
        yield
        return
    import aam

    doctest_namespace.update(np=np, aam=aam)
    old = os.getcwd()
    os.chdir(ROOT)
    try:
        yield
    finally:
        os.chdir(old)
