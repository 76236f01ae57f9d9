"""How a process pool's workers start: from a clean server that has imported `aam` once.

Where the platform has one, workers are forked from a ``forkserver`` that
imported :mod:`aam.batch` (OpenCV, numpy and the fitting code) when it
started, never from the parent, which may hold threads; elsewhere they are
spawned. Importing that is most of a worker's start (about half a second
here), so the ``aam`` command starts the server as soon as it sees that its
arguments ask for more than one job (:func:`start_for_arguments`), and the
server imports while the command itself imports and loads its model.

This module imports nothing of `aam`, so that the command can call it first.

Examples
--------
>>> asks_for_pool(["fit", "face68", "photos/", "--out", "fits/", "--jobs", "2"])
True
>>> asks_for_pool(["fit", "face68", "photos/", "--out", "fits/"])
False
>>> asks_for_pool(["track", "face68", "a.mp4", "--jobs", "2", "--scheduler", "tcp://host:8786"])   # Dask's
False
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Sequence

__all__ = ["pool_context", "asks_for_pool", "start_for_arguments"]

#: What the server imports when it starts (what every worker's task needs).
PRELOAD = ["aam.batch"]

#: Set in the server's environment where this process's has none of them: BLAS then starts on one thread
#: in the server and every worker forked from it (the pool's parallelism is its processes). With BLAS
#: on its default threads, the workers' first fits began 0.25-0.35 s later (LFPW's test set, 2 cores).
ONE_THREAD_ENVIRONMENT = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def pool_context(start: bool = False):
    """The multiprocessing context of every pool: ``forkserver`` with :data:`PRELOAD`, else ``spawn``.

    `start`: start the server now (it imports while this process goes on); a server already
    running is kept. A server started here has :data:`ONE_THREAD_ENVIRONMENT`.
    """
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        if start:
            _start_server()
        return ctx
    return multiprocessing.get_context("spawn")


def _start_server() -> None:
    """Start the forkserver (when it is not running) with :data:`ONE_THREAD_ENVIRONMENT` where this
    process's environment has none of its variables; this process's environment as it was after."""
    from multiprocessing import forkserver
    added = {} if any(k in os.environ for k in ONE_THREAD_ENVIRONMENT) else ONE_THREAD_ENVIRONMENT
    os.environ.update(added)
    try:
        forkserver.ensure_running()
    finally:
        for key in added:
            del os.environ[key]


def asks_for_pool(argv: Sequence[str]) -> bool:
    """Whether ``aam`` command arguments ask for a process pool: ``--jobs N`` (or ``--jobs=N``) with N
    other than 1 (0 is one per core) on a machine of several cores, and no ``--scheduler`` (Dask's).
    A best guess before the arguments are parsed: a wrong one costs an idle server, nothing else."""
    argv = [str(a) for a in argv]
    if any(a == "--scheduler" or a.startswith("--scheduler=") for a in argv):
        return False
    jobs = None
    for k, a in enumerate(argv):
        if a == "--jobs" and k + 1 < len(argv):
            jobs = argv[k + 1]
        elif a.startswith("--jobs="):
            jobs = a.split("=", 1)[1]
    if jobs is None or not jobs.isdigit():
        return False
    return int(jobs) > 1 or (int(jobs) == 0 and (os.cpu_count() or 1) > 1)


def start_for_arguments(argv: Sequence[str]) -> bool:
    """Start the pool's server now when `argv` :func:`asks_for_pool`; whether it did."""
    if not asks_for_pool(argv):
        return False
    pool_context(start=True)
    return True
