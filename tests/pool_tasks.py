"""Tasks for tests that run on a process pool: a module of its own, which the pool's workers import
by name (a test module imports ``conftest``, which in a worker may be another one)."""

import os


def stamped(model):
    """A `prepare`: the model with the process it was prepared in."""
    return {**model, "prepared_in": os.getpid()}


def where_run(model, item):
    """A task: where the model was prepared, where the item runs, and the item times ``model["k"]``."""
    return model["prepared_in"], os.getpid(), item * model["k"]
