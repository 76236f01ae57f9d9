"""Threads: BLAS (under numpy) on one, where the parallelism is elsewhere; and a map on a few of this
process's own threads, for work on what it holds.

A sum over a large basis is split over the BLAS threads, so their number changes its last bits
(a Dask worker has one by default, a laptop eight); and on a busy machine, or with one process
per core, BLAS threads only fight over the cores: training on IMM took 20-22 s with OpenBLAS's
two threads and 11-13 s with one on this project's loaded 2-core machine (the same test errors to
1e-16). Training and every item of a batch run on one thread.

Work whose data this process holds (a training's views, its textures) is split instead into
pieces each computed the same way on one BLAS thread, which :func:`map_on_threads` runs on a few
threads of this process (OpenCV, BLAS and the compiled loops run without the GIL), and whose
results are then combined in the same order whatever the number of threads: the same bits.
"""

from __future__ import annotations

import contextlib
import functools
import sys
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor

from threadpoolctl import ThreadpoolController

__all__ = ["one_blas_thread", "on_one_blas_thread", "one_opencv_thread", "map_on_threads"]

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


@contextlib.contextmanager
def one_opencv_thread():
    """A context in which OpenCV runs its parallel loops on one thread (``cv2.setNumThreads``, for the whole
    process), restored after: for work already spread over threads of its own. On 2 cores, BlazeFace on
    300 LFPW training images took 3.5 s of CPU on one thread, 4.2 s on OpenCV's two.

    >>> import cv2
    >>> before = cv2.getNumThreads()
    >>> with one_opencv_thread():
    ...     cv2.getNumThreads()
    1
    >>> cv2.getNumThreads() == before
    True
    """
    import cv2
    before = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(before)


def map_on_threads(function: Callable, items: Iterable, threads: int = 1, ahead: int = 2) -> Iterator:
    """``function(item)`` of each item, in order, computed on `threads` threads of this process (here,
    one after the other, when 1); the items are read as the work goes, at most `ahead` per thread in
    flight. The first error raised by `function` is raised here, in order.

    >>> list(map_on_threads(lambda x: x * x, range(5), threads=2))
    [0, 1, 4, 9, 16]
    """
    if threads <= 1:
        yield from map(function, items)
        return
    pool = ThreadPoolExecutor(threads, thread_name_prefix="aam-work")
    pending = deque()
    try:
        for item in items:
            pending.append(pool.submit(function, item))
            if len(pending) >= threads * ahead:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
