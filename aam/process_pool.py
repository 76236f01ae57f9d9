"""How a process pool's workers start: from a clean server that has imported `aam` once.

Where the platform has one, workers are forked from a ``forkserver`` that
imported :mod:`aam.batch` (OpenCV, numpy and the fitting code) when it
started, never from the parent, which may hold threads; elsewhere they are
spawned. Importing that is most of a worker's start (about half a second
here), so the ``aam`` command starts the server as soon as it sees that its
arguments ask for more than one job (:func:`start_for_arguments`), and the
server imports, and loads the model the command names with its fitters
(:mod:`aam.pool_server`), while the command itself imports and loads it: the
workers forked from the server then start with it. The server ends at once with
the command (:func:`aam.pool_server.end_at_once`).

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

import mmap
import multiprocessing
import os
import tempfile
from collections.abc import Sequence
from multiprocessing import reduction

__all__ = ["pool_context", "asks_for_pool", "named_model", "start_for_arguments", "SharedBytes"]

#: What the server imports when it starts: what every worker's task needs, and the model the command
#: names (:mod:`aam.pool_server`, through :data:`MODEL_ENVIRONMENT`).
PRELOAD = ["aam.batch", "aam.pool_server"]

#: The server's environment variable naming the model it loads for its workers (``COMMAND:MODEL``).
MODEL_ENVIRONMENT = "AAM_POOL_MODEL"

#: Set in the environment of a server this module starts: the server then ends at once with this
#: process (:func:`aam.pool_server.end_at_once`); taken out of it there, so that its workers lack it.
SERVER_ENVIRONMENT = "AAM_POOL_SERVER"

#: The commands whose model the server loads (:func:`named_model`, :func:`aam.batch.hold_model`).
MODEL_COMMANDS = ("fit", "eval", "track")

#: Set in the server's environment where this process's has none of them: BLAS then starts on one thread
#: in the server and every worker forked from it (the pool's parallelism is its processes). With BLAS
#: on its default threads, the workers' first fits began 0.25-0.35 s later (LFPW's test set, 2 cores).
ONE_THREAD_ENVIRONMENT = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def pool_context(start: bool = False, model: str | None = None):
    """The multiprocessing context of every pool: ``forkserver`` with :data:`PRELOAD`, else ``spawn``.

    `start`: start the server now (it imports while this process goes on); a server already
    running is kept. A server started here has :data:`ONE_THREAD_ENVIRONMENT`, and loads `model`
    (``COMMAND:MODEL``) for its workers when given.
    """
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        if start:
            _start_server(model)
        return ctx
    return multiprocessing.get_context("spawn")


def _start_server(model: str | None = None) -> None:
    """Start the forkserver (when it is not running) with :data:`ONE_THREAD_ENVIRONMENT` where this
    process's environment has none of its variables, `model` in :data:`MODEL_ENVIRONMENT`, and
    :data:`SERVER_ENVIRONMENT`; this process's environment as it was after."""
    from multiprocessing import forkserver
    added = {} if any(k in os.environ for k in ONE_THREAD_ENVIRONMENT) else dict(ONE_THREAD_ENVIRONMENT)
    if model is not None and MODEL_ENVIRONMENT not in os.environ:
        added[MODEL_ENVIRONMENT] = model
    if SERVER_ENVIRONMENT not in os.environ:
        added[SERVER_ENVIRONMENT] = "1"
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


def named_model(argv: Sequence[str]) -> str | None:
    """``COMMAND:MODEL`` of an ``aam fit`` / ``eval`` / ``track`` command line (its first argument after
    the command), else None: a guess before the arguments are parsed, as :func:`asks_for_pool`'s.

    >>> named_model(["fit", "face68", "photos/", "--jobs", "2"]), named_model(["train", "data/", "--jobs", "2"])
    ('fit:face68', None)
    """
    argv = [str(a) for a in argv]
    if len(argv) < 2 or argv[0] not in MODEL_COMMANDS or argv[1].startswith("-"):
        return None
    return f"{argv[0]}:{argv[1]}"


def start_for_arguments(argv: Sequence[str]) -> bool:
    """Start the pool's server now when `argv` :func:`asks_for_pool`, loading the model it names
    (:func:`named_model`) for the workers; whether it did."""
    if not asks_for_pool(argv):
        return False
    pool_context(start=True, model=named_model(argv))
    return True


class SharedBytes:
    """Bytes for a pool's workers, in an anonymous file that each worker of a ``forkserver`` pool gets as
    a descriptor when it starts (as multiprocessing sends a pipe's end), instead of through the pipe
    that starts it, and reads only if it needs them (:meth:`read`).

    That pipe holds 64 KB: each worker's start read a model's 6.8 MB through it before the next
    worker could start (0.12 s each), and a worker forked from a server that holds the model
    already never needed them. Only for a context that can send descriptors (:func:`sends_files`).

    >>> shared = SharedBytes(b"a model's pickle")
    >>> shared.read()
    b"a model's pickle"
    >>> shared.close()
    """

    def __init__(self, data: bytes):
        if hasattr(os, "memfd_create"):
            self._fd = os.memfd_create("aam-shared-bytes")
        else:
            with tempfile.TemporaryFile() as unlinked:       # (gone with its last descriptor)
                self._fd = os.dup(unlinked.fileno())
        try:
            with open(self._fd, "wb", closefd=False) as f:
                f.write(data)
        except BaseException:
            self.close()
            raise

    def __reduce__(self):
        return _inherited, (reduction.DupFd(self._fd),)

    def read(self) -> bytes:
        """The bytes (any number of workers at once: no shared file offset)."""
        size = os.fstat(self._fd).st_size
        if size == 0:
            return b""
        with mmap.mmap(self._fd, size, access=mmap.ACCESS_READ) as view:
            return view[:]

    def close(self) -> None:
        """Close this process's descriptor (the file is gone with the last one)."""
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def _inherited(dup) -> SharedBytes:
    shared = SharedBytes.__new__(SharedBytes)
    shared._fd = dup.detach()
    return shared


def sends_files(context) -> bool:
    """Whether a pool of this multiprocessing `context` can give its workers :class:`SharedBytes`."""
    return context.get_start_method() == "forkserver"
