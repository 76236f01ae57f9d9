"""Threads of the linear algebra (BLAS) under numpy: one, where the parallelism is elsewhere.

A sum over a large basis is split over the BLAS threads, so their number changes its last bits
(a Dask worker has one by default, a laptop eight); and on a busy machine, or with one process
per core, BLAS threads only fight over the cores: training on IMM took 20-22 s with OpenBLAS's
two threads and 11-13 s with one on this project's loaded 2-core machine (the same test errors to
1e-16). Training and every item of a batch run on one thread.
"""

from __future__ import annotations

import functools
import sys

from threadpoolctl import ThreadpoolController

__all__ = ["one_blas_thread", "on_one_blas_thread"]

_CONTROLLER = None
_MODULES = 0                      # len(sys.modules) when the controller was made


def one_blas_thread():
    """A context in which BLAS (numpy's OpenBLAS, MKL) runs on one thread (threadpoolctl).

    >>> import numpy as np
    >>> with one_blas_thread():
    ...     float(np.ones(1000) @ np.ones(1000))
    1000.0
    """
    global _CONTROLLER, _MODULES
    if _CONTROLLER is None or len(sys.modules) != _MODULES:
        # a controller knows the libraries loaded when it was made: scipy.linalg brings its own OpenBLAS,
        # which left on two threads took 1.8 s for a Cholesky factor that takes 0.09 s on one (loaded machine)
        _CONTROLLER, _MODULES = ThreadpoolController(), len(sys.modules)
    return _CONTROLLER.limit(limits=1, user_api="blas")


def on_one_blas_thread(func):
    """`func`, run inside :func:`one_blas_thread` (a decorator)."""
    @functools.wraps(func)
    def run(*args, **kwargs):
        with one_blas_thread():
            return func(*args, **kwargs)
    return run
