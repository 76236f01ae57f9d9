"""Imported by a pool's server as it starts (:data:`aam.process_pool.PRELOAD`): it loads the model its
environment names (:data:`aam.process_pool.MODEL_ENVIRONMENT`, ``COMMAND:MODEL``, which
:func:`aam.process_pool.start_for_arguments` sets from an ``aam fit`` / ``eval`` / ``track`` command
line), so that every worker forked from it starts with that model and its fitters
(:func:`aam.batch.hold_model`). Without the variable, or with a model that does not load, it does
nothing.
"""

import os

from .batch import hold_model
from .process_pool import MODEL_ENVIRONMENT

__all__ = ["HELD"]

#: Whether this process holds that model.
HELD = hold_model(os.environ[MODEL_ENVIRONMENT]) if os.environ.get(MODEL_ENVIRONMENT) else False
