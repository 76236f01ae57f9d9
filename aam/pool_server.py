"""What a pool's server does beyond multiprocessing's ``forkserver``: imported by it as it starts
(:data:`aam.process_pool.PRELOAD`). A server that :mod:`aam.process_pool` started
(:data:`aam.process_pool.SERVER_ENVIRONMENT`) ends at once when its parent does (:func:`end_at_once`),
without the interpreter's teardown.
"""

import atexit
import os
import sys

from .process_pool import SERVER_ENVIRONMENT

__all__ = ["end_at_once"]


def end_at_once() -> None:
    """The server's end, once its parent has gone: its output flushed, then :func:`os._exit`.

    The teardown it skips (freeing OpenCV, numpy and what its workers' tasks imported: 0.1-0.16 s
    measured) has nothing to save or remove, and whoever reads the parent's output waits for it,
    since the server holds the parent's stdout and stderr. Its exit status is 0; no one reads it.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    os._exit(0)


if os.environ.pop(SERVER_ENVIRONMENT, None) is not None:   # (not for the workers, nor what they start)
    atexit.register(end_at_once)   # after multiprocessing's own: first to run
