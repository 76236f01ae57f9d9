"""Dense image features the appearance model can be built on.

- ``"intensity"``: the gray levels themselves (one channel).
- ``"igo"``: image gradient orientations (Tzimiropoulos et al.), the cosine
  and sine of the 3x3 Sobel gradient's direction at every pixel (two
  channels; computed by :func:`aam.compiled.gradient_orientations`). They
  ignore gradient strength, so they are unchanged by lighting gain and
  bias and much less sensitive to identity and background than intensities:
  the classical choice that makes AAMs work on faces in the wild.
"""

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
    """Downscale a 2-D float32 `image` by `factor` (<= 1) with area averaging, so a frame sampled from it does not alias.

    The integer part of the reduction is an exact block average, the rest
    (less than 2x) an area resize of the smaller image; both are the
    values of ``cv2.INTER_AREA`` (:func:`aam.compiled.block_average`,
    :func:`aam.compiled.area_resize`, each 2-3x faster than OpenCV's). The
    integer step drops the last (at most ``k-1``) rows and columns.

    Returns
    -------
    image : ndarray
    f : (2,) ndarray
        Per-axis factors actually applied: a point ``p`` maps to ``(p + 0.5) * f - 0.5``.
    """
    if np.ndim(image) != 2:
        raise ValueError(f"downscale: expected a 2-D image, got shape {np.shape(image)}")
    if factor >= 0.999:
        return image, np.array([1.0, 1.0])
    from . import compiled

    image = np.ascontiguousarray(image, dtype=np.float32)
    small, fx, fy = compiled.downscale(image, 0, image.shape[1], float(factor))
    return small, np.array([fx, fy])
