"""Dense image features the appearance model can be built on.

- ``"intensity"``: the gray levels themselves (one channel).
- ``"igo"``: image gradient orientations (Tzimiropoulos et al.), the cosine
  and sine of the 3x3 Sobel gradient's direction at every pixel (two
  channels; computed by :func:`aam.compiled.gradient_orientations`). They
  ignore gradient strength, so they are unchanged by lighting gain and
  bias and much less sensitive to identity and background than intensities:
  the classical choice that makes AAMs work on faces in the wild.
"""

import cv2
import numpy as np

__all__ = ["FEATURES", "compute_features", "n_channels", "downscale"]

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
    if gray.ndim != 2 or min(gray.shape) < 2:
        raise ValueError(f"features: igo needs a 2-D image of at least 2 x 2 pixels, got {gray.shape}")
    from . import compiled

    out = np.empty(gray.shape + (2,), np.float32)
    compiled.gradient_orientations(np.ascontiguousarray(gray), out)   # 3x3 Sobel, 0 where flat
    return out


def _check(kind):
    if kind not in FEATURES:
        raise ValueError(f"features: unknown kind {kind!r}; choose one of {', '.join(FEATURES)}")


def downscale(image, factor):
    """Downscale `image` by `factor` (<= 1) with area averaging, so a frame sampled from it does not alias.

    An integer part of the reduction is OpenCV's exact block average (its fast
    path), the rest (less than 2x) a general area resize of the smaller image:
    2-3x faster than one general ``INTER_AREA`` resize of the whole image, with
    nearly the same pixels. The integer step drops the last (at most ``k-1``)
    rows and columns.

    Returns
    -------
    image : ndarray
    f : (2,) ndarray
        Per-axis factors actually applied: a point ``p`` maps to ``(p + 0.5) * f - 0.5``.
    """
    if factor >= 0.999:
        return image, np.array([1.0, 1.0])
    h, w = image.shape[:2]
    k = int(np.floor(1.0 / factor + 1e-9))
    if k >= 2 and h >= 2 * k and w >= 2 * k:
        h, w = h // k * k, w // k * k
        image = cv2.resize(image[:h, :w], (w // k, h // k), interpolation=cv2.INTER_AREA)
    nw, nh = max(2, int(round(w * factor))), max(2, int(round(h * factor)))
    if (nw, nh) != (image.shape[1], image.shape[0]):
        image = cv2.resize(image, (nw, nh), interpolation=cv2.INTER_AREA)
    return image, np.array([nw / w, nh / h])
