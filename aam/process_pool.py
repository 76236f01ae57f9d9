"""How a process pool's workers start: forked from this process when that is safe, else from a server.

On Linux, a pool started while this process runs one thread (nothing another
thread holds can be left locked in a child) forks its workers from this
process (:func:`forks_here`): they start at once with the model as it is here,
its fitters built, neither pickled nor imported again. Otherwise the workers are
forked from a ``forkserver`` that imported :mod:`aam.batch` (OpenCV, numpy and
the fitting code) when it started, never from this process, which may hold
threads; where there is none, they are spawned.

The ``aam`` command sees first thing whether its arguments ask for more than
one job (:func:`prepare_for_arguments`). Then, for ``fit``, ``eval`` and
``track`` on Linux, it starts BLAS on one thread, so that it stays on one thread
and its workers fork from it; for the others, or elsewhere, it starts the server,
which imports while the command does, and which ends at once with it
(:func:`aam.pool_server.end_at_once`).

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
import sys
import tempfile
from collections.abc import Sequence
from multiprocessing import reduction

__all__ = ["pool_context", "forks_here", "asks_for_pool", "prepare_for_arguments", "SharedBytes", "sends_files"]

#: What the server imports when it starts: what every worker's task needs, and its own end.
PRELOAD = ["aam.batch", "aam.pool_server"]

#: The commands whose pool forks from the command on Linux (:func:`prepare_for_arguments`): a model's
#: fits, on one BLAS thread each.
FORKING_COMMANDS = ("fit", "eval", "track")

#: Set in the environment of a server this module starts: the server then ends at once with this
#: process (:func:`aam.pool_server.end_at_once`); taken out of it there, so that its workers lack it.
SERVER_ENVIRONMENT = "AAM_POOL_SERVER"

#: Where the environment has none of them: set in the server's, so that BLAS starts on one thread in the
#: server and every worker forked from it (the pool's parallelism is its processes; with BLAS on its
#: default threads, the workers' first fits began 0.25-0.35 s later, LFPW's test set, 2 cores); and in the
#: ``aam`` command's own for a pool that forks from it (:func:`prepare_for_arguments`).
ONE_THREAD_ENVIRONMENT = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

#: Whether pools may fork from the process that starts them here (:func:`forks_here`): Linux only
#: (macOS's system libraries are not safe in a forked child that does not exec).
FORKING_PLATFORM = sys.platform.startswith("linux")


def forks_here() -> bool:
    """Whether a pool started now forks its workers from this process: on Linux, when this process runs
    one thread (counted by the kernel, native threads too: BLAS's, OpenCV's, a progress bar's)."""
    if not FORKING_PLATFORM:
        return False
    try:
        with open("/proc/self/status", "rb") as status:
            return any(line.split() == [b"Threads:", b"1"] for line in status)
    except OSError:                            # no /proc: never
        return False


def pool_context(start: bool = False, fork: bool = True):
    """The multiprocessing context of a pool started now: ``fork`` when :func:`forks_here` (and `fork`),
    else ``forkserver`` with :data:`PRELOAD`, else ``spawn``.

    `start`: start the server now when the pool is to use it (it imports while this process goes
    on); a server already running is kept. A server started here has :data:`ONE_THREAD_ENVIRONMENT`.
    """
    if fork and forks_here():
        return multiprocessing.get_context("fork")
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)
        if start:
            _start_server()
        return ctx
    return multiprocessing.get_context("spawn")


def _start_server() -> None:
    """Start the forkserver (when it is not running) with :data:`ONE_THREAD_ENVIRONMENT` where this
    process's environment has none of its variables, and :data:`SERVER_ENVIRONMENT`; this process's
    environment as it was after."""
    from multiprocessing import forkserver
    added = _one_thread_environment()
    if SERVER_ENVIRONMENT not in os.environ:
        added[SERVER_ENVIRONMENT] = "1"
    os.environ.update(added)
    try:
        forkserver.ensure_running()
    finally:
        for key in added:
            del os.environ[key]


def _one_thread_environment() -> dict:
    """:data:`ONE_THREAD_ENVIRONMENT`, or nothing where this process's environment sets any of it."""
    return {} if any(k in os.environ for k in ONE_THREAD_ENVIRONMENT) else dict(ONE_THREAD_ENVIRONMENT)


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


def prepare_for_arguments(argv: Sequence[str]) -> str | None:
    """Ready this process, before it imports numpy, for the pool `argv` asks for (:func:`asks_for_pool`):
    ``"fork"`` for a command of :data:`FORKING_COMMANDS` on Linux (BLAS to start on one thread here,
    :data:`ONE_THREAD_ENVIRONMENT`, so that the workers fork from this process), ``"server"`` for any
    other (the server started now), None when `argv` asks for no pool.

    >>> prepare_for_arguments(["fit", "face68", "photos/"]) is None
    True
    """
    if not asks_for_pool(argv):
        return None
    if str(argv[0]) in FORKING_COMMANDS and FORKING_PLATFORM:
        os.environ.update(_one_thread_environment())
        return "fork"
    pool_context(start=True, fork=False)
    return "server"


class SharedBytes:
    """Bytes for a pool's workers, in an anonymous file that each worker of a ``forkserver`` pool gets as
    a descriptor when it starts (as multiprocessing sends a pipe's end), instead of through the pipe
    that starts it, and reads (:meth:`read`).

    That pipe holds 64 KB: each worker's start read a model's 6.8 MB through it before the next
    worker could start (0.12 s each). Only for a context that can send descriptors
    (:func:`sends_files`).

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
