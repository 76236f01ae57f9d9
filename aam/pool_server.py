"""What a pool's server does beyond multiprocessing's ``forkserver``: imported by it as it starts
(:data:`aam.process_pool.PRELOAD`).

- It loads the model its environment names (:data:`aam.process_pool.MODEL_ENVIRONMENT`,
  ``COMMAND:MODEL``, which :func:`aam.process_pool.start_for_arguments` sets from an ``aam fit`` /
  ``eval`` / ``track`` command line), so that every worker forked from it starts with that model and
  its fitters (:func:`aam.batch.hold_model`). Without the variable, or with a model that does not
  load, it does nothing.
- A server that :mod:`aam.process_pool` started (:data:`aam.process_pool.SERVER_ENVIRONMENT`) ends at
  once when its parent does (:func:`end_at_once`), without the interpreter's teardown.
"""

import atexit
import os
import sys

from .batch import hold_model
from .process_pool import MODEL_ENVIRONMENT, SERVER_ENVIRONMENT

__all__ = ["HELD", "end_at_once"]


def end_at_once() -> None:
    """The server's end, once its parent has gone: its output flushed, then :func:`os._exit`.

    The teardown it skips (freeing the model, OpenCV and numpy: 0.1-0.16 s measured) has nothing to
    save or remove, and whoever reads the command's output waits for it, since the server holds
    the command's stdout and stderr. Its exit status is 0; no one reads it.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    os._exit(0)


#: Whether this process holds that model.
HELD = hold_model(os.environ[MODEL_ENVIRONMENT]) if os.environ.get(MODEL_ENVIRONMENT) else False

if os.environ.pop(SERVER_ENVIRONMENT, None) is not None:   # (not for the workers, nor what they start)
    atexit.register(end_at_once)   # after multiprocessing's own: first to run
