"""Dense image features the appearance model can be built on.

- ``"intensity"``: the gray levels themselves (one channel).
- ``"igo"``: image gradient orientations (Tzimiropoulos et al.), the cosine
  and sine of the gradient direction at every pixel (two channels). They
  ignore gradient strength, so they are unchanged by lighting gain and
  bias and much less sensitive to identity and background than intensities:
  the classical choice that makes AAMs work on faces in the wild.
"""

import cv2
import numpy as np

__all__ = ["FEATURES", "compute_features", "n_channels"]

FEATURES = ("intensity", "igo")
_CHANNELS = {"intensity": 1, "igo": 2}


def n_channels(kind):
    """Number of channels the feature `kind` produces per pixel."""
    _check(kind)
    return _CHANNELS[kind]


def compute_features(gray, kind="intensity"):
    """Compute the dense feature `kind` of a float32 gray image.

    Returns ``(H, W)`` for one channel, ``(H, W, C)`` float32 otherwise.
    """
    _check(kind)
    gray = np.asarray(gray, dtype=np.float32)
    if kind == "intensity":
        return gray
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
    magnitude = np.sqrt(gx * gx + gy * gy)
    flat = magnitude < 1e-3                     # no gradient: no orientation
    magnitude[flat] = 1.0
    out = np.stack([gx / magnitude, gy / magnitude], axis=2)
    out[flat] = 0.0
    return out


def _check(kind):
    if kind not in FEATURES:
        raise ValueError(f"features: unknown kind {kind!r}; choose one of {', '.join(FEATURES)}")
