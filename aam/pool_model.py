"""Imported by a pool's server as it starts (:data:`aam.process_pool.PRELOAD`): it loads the model its
environment names (:data:`ENVIRONMENT`, ``COMMAND:MODEL``, which :func:`aam.process_pool.start_for_arguments`
sets from an ``aam fit`` / ``eval`` / ``track`` command line), so that every worker forked from it
starts with that model and its fitters (:func:`aam.batch.hold_model`). Without the variable, or with
a model that does not load, it does nothing.
"""

import os

from .batch import hold_model

__all__ = ["ENVIRONMENT", "HELD"]

#: The environment variable that names the model, ``COMMAND:MODEL``.
ENVIRONMENT = "AAM_POOL_MODEL"

#: Whether this process holds that model.
HELD = hold_model(os.environ[ENVIRONMENT]) if os.environ.get(ENVIRONMENT) else False
