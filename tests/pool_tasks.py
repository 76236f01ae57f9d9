"""Tasks for tests that run on a process pool: a module of its own, which the pool's workers import
by name (a test module imports ``conftest``, which in a worker may be another one)."""

import os


def stamped(model):
    """A `prepare`: the model with the process it was prepared in."""
    return {**model, "prepared_in": os.getpid()}


def where_run(model, item):
    """A task: where the model was prepared, where the item runs, and the item times ``model["k"]``."""
    return model["prepared_in"], os.getpid(), item * model["k"]


def opencv_threads(model, item):
    """A task: the threads OpenCV's parallel loops run on where the item runs."""
    import cv2
    return cv2.getNumThreads()


def blas_threads(model, item):
    """A task: the threads of each BLAS library loaded where the item runs."""
    from threadpoolctl import threadpool_info
    return sorted({lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"})


def environment(model, item):
    """A task: the value of the environment variable `item` where it runs (None when unset)."""
    return os.environ.get(item)


def lineage(model, item):
    """A task: where the model was prepared, where the item runs, and that process's parent."""
    return model["prepared_in"], os.getpid(), os.getppid()


_KEPT = None


def keep_shared(shared):
    """An initializer: read and keep the `aam.process_pool.SharedBytes` the pool was given."""
    global _KEPT
    _KEPT = shared.read()
    shared.close()


def kept_digest(item):
    """A task: the SHA-256 of the bytes :func:`keep_shared` kept in this worker."""
    import hashlib
    return hashlib.sha256(_KEPT).hexdigest()


def dies_on(model, item):
    """A task: the item, unless it is in ``model["deadly"]``: then its worker is killed (as by the kernel
    for memory, or a crash in native code)."""
    import signal
    if item in model["deadly"]:
        os.kill(os.getpid(), signal.SIGKILL)
    return item
