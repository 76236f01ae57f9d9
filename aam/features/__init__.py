"""Dense image features the appearance model can be built on, and the reductions that feed them.

- ``"intensity"``: the gray levels themselves (one channel).
- ``"igo"``: image gradient orientations (Tzimiropoulos et al.), the cosine
  and sine of the 3x3 Sobel gradient's direction at every pixel (two
  channels; :mod:`.igo`). They ignore gradient strength, so they are
  unchanged by lighting gain and bias and much less sensitive to identity
  and background than intensities: the classical choice that makes AAMs
  work on faces in the wild.

:func:`downscale` brings an image to a frame's resolution by area
averaging (:mod:`.resize`), so a frame sampled from it does not alias.

Examples
--------
>>> gray = np.tile(np.arange(8, dtype=np.float32), (6, 1))      # brightens to the right
>>> igo = compute_features(gray, "igo")
>>> igo.shape, igo[3, 4].tolist()                                # the gradient points along +x
((6, 8, 2), [1.0, 0.0])
>>> small, f = downscale(gray, 0.5)
>>> small.shape, f.tolist()
((3, 4), [0.5, 0.5])
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ImageError, ParameterError, ParameterTypeError
from .igo import gradient_orientations
from .resize import area_resize, block_average, downscale_rows

__all__ = ["FEATURES", "compute_features", "n_channels", "downscale", "gradient_orientations", "block_average",
           "area_resize", "downscale_rows"]

FEATURES = ("intensity", "igo")
_CHANNELS = {"intensity": 1, "igo": 2}


def n_channels(kind: str) -> int:
    """Number of channels the feature `kind` produces per pixel."""
    _check(kind)
    return _CHANNELS[kind]


def compute_features(gray: ArrayLike, kind: str = "intensity") -> np.ndarray:
    """Compute the dense feature `kind` of a float32 gray image.

    Returns ``(H, W)`` for one channel, ``(H, W, C)`` float32 otherwise.
    """
    _check(kind)
    try:
        gray = np.asarray(gray, dtype=np.float32)
    except (TypeError, ValueError):
        raise ImageError(f"gray: expected a float32 gray image, got {gray!r:.80}") from None
    if kind == "intensity":
        return gray
    if gray.ndim != 2 or min(gray.shape) < 2:
        raise ParameterError(f"features: igo needs a 2-D image of at least 2 x 2 pixels, got {gray.shape}")
    out = np.empty(gray.shape + (2,), np.float32)
    gradient_orientations(np.ascontiguousarray(gray), out)   # 3x3 Sobel, 0 where flat
    return out


def _check(kind):
    if not isinstance(kind, str):
        raise ParameterTypeError(f"features: expected one of {', '.join(FEATURES)}, got {kind!r}")
    if kind not in FEATURES:
        raise ParameterError(f"features: unknown kind {kind!r}; choose one of {', '.join(FEATURES)}")


def downscale(image: ArrayLike, factor: float) -> tuple[np.ndarray, np.ndarray]:
    """Downscale a 2-D float32 `image` by `factor` (<= 1) with area averaging, so a frame sampled from it does not alias.

    The integer part of the reduction is an exact block average, the rest
    (less than 2x) an area resize of the smaller image; both are the
    values of ``cv2.INTER_AREA`` (:func:`~aam.features.resize.block_average`,
    :func:`~aam.features.resize.area_resize`, each 2-3x faster than
    OpenCV's). The integer step drops the last (at most ``k-1``) rows and
    columns.

    Returns
    -------
    image : ndarray
    f : (2,) ndarray
        Per-axis factors actually applied: a point ``p`` maps to ``(p + 0.5) * f - 0.5``.
    """
    if np.ndim(image) != 2:
        raise ParameterError(f"downscale: expected a 2-D image, got shape {np.shape(image)}")
    if isinstance(factor, (bool, np.bool_)) or not isinstance(factor, (int, float, np.integer, np.floating)):
        raise ParameterTypeError(f"factor: expected a number, got {factor!r}")
    if not 0.0 < factor < np.inf:
        raise ParameterError(f"factor: expected a finite number > 0, got {factor!r}")
    if factor >= 0.999:
        return image, np.array([1.0, 1.0])
    image = np.ascontiguousarray(image, dtype=np.float32)
    small, fx, fy = downscale_rows(image, 0, image.shape[1], float(factor))
    return small, np.array([fx, fy])
