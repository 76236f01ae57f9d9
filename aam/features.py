"""Dense image features the appearance model can be built on."""

import numpy as np

__all__ = ["FEATURES", "compute_features", "n_channels"]

FEATURES = ("intensity",)


def n_channels(kind):
    """Number of channels the feature `kind` produces per pixel."""
    _check(kind)
    return 1


def compute_features(gray, kind="intensity"):
    """Compute the dense feature `kind` of a float32 gray image.

    Returns ``(H, W)`` for one channel, ``(H, W, C)`` otherwise.
    """
    _check(kind)
    return np.asarray(gray, dtype=np.float32)


def _check(kind):
    if kind not in FEATURES:
        raise ValueError(f"features: unknown kind {kind!r}; choose one of {', '.join(FEATURES)}")
