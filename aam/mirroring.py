"""Mirrored training faces: the image flipped left to right, the landmarks renumbered.

A face seen in a mirror is another plausible face of the same family; a
model trained on both has twice the examples and no left/right bias.
Flipping moves the subject's right eye to where the left one was, so the
landmarks are not only reflected (``x -> width - 1 - x``) but renumbered by
the markup's *mirror permutation*: point ``i`` of the mirrored face is point
``permutation[i]`` of the original, reflected.

Examples
--------
>>> image = np.zeros((4, 6), np.uint8)
>>> image[1, 0] = 255                                      # a bright pixel at x = 0
>>> points = np.array([[0.0, 1.0], [5.0, 2.0]])           # two points, a left-right pair
>>> flipped, moved = mirror(image, points, (1, 0))
>>> int(flipped[1, 5]), moved.tolist()                     # the pixel at x = 5; point 0 now at the right
(255, [[0.0, 2.0], [5.0, 1.0]])
>>> len(IBUG68_MIRROR), IBUG68_MIRROR[36], IBUG68_MIRROR[30]  # right eye corner <-> left; nose tip stays
(68, 45, 30)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import cv2
import numpy as np

from .errors import ParameterError
from .validation import as_points, check_image

__all__ = ["IBUG68_MIRROR", "mirror", "mirrored", "mirror_permutation"]


def _pairs(*pairs):
    perm = list(range(68))
    for a, b in pairs:
        perm[a], perm[b] = b, a
    return tuple(perm)


#: The mirror permutation of the 68-point iBUG / 300-W markup (0-based): the jaw reversed, the brows,
#: eyes, nostrils and lip corners swapped left for right; nose bridge, nose tip, lip midpoints stay.
IBUG68_MIRROR = _pairs(*[(i, 16 - i) for i in range(8)],                        # jaw
                       (17, 26), (18, 25), (19, 24), (20, 23), (21, 22),        # brows
                       (31, 35), (32, 34),                                      # lower nose
                       (36, 45), (37, 44), (38, 43), (39, 42), (40, 47), (41, 46),   # eyes
                       (48, 54), (49, 53), (50, 52), (55, 59), (56, 58),        # outer lips
                       (60, 64), (61, 63), (65, 67))                            # inner lips


def mirror_permutation(n_points: int, permutation: Sequence[int] | None = None) -> np.ndarray:
    """The mirror permutation for `n_points` landmarks: `permutation` checked, or the iBUG 68 one.

    Raises
    ------
    ParameterError
        When none is given for a markup other than 68 points, or `permutation`
        is not a permutation of ``0 .. n_points - 1`` that is its own inverse.
    """
    if permutation is None:
        if n_points != 68:
            raise ParameterError(f"mirror: give the mirror permutation of a {n_points}-point markup "
                                 "(only the 68-point iBUG one is built in)")
        permutation = IBUG68_MIRROR
    perm = np.asarray(permutation)
    if perm.shape != (n_points,) or not np.issubdtype(perm.dtype, np.integer) \
            or not np.array_equal(np.sort(perm), np.arange(n_points)):
        raise ParameterError(f"mirror: expected a permutation of 0 .. {n_points - 1}, got {permutation!r}")
    if not np.array_equal(perm[perm], np.arange(n_points)):
        raise ParameterError("mirror: the permutation must be its own inverse (point i and its mirror swap)")
    return perm.astype(np.intp)


def mirror(image: np.ndarray, points, permutation: Sequence[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """`image` flipped left to right and `points` reflected and renumbered (see the module docstring).

    Parameters
    ----------
    image : ndarray
        As OpenCV holds it; only its width is needed for the points.
    points : (N, 2) array_like
    permutation : sequence of int, optional
        The markup's mirror permutation; the iBUG 68 one for 68 points.
    """
    height, width = check_image(image)
    pts = as_points(points)
    perm = mirror_permutation(len(pts), permutation)
    reflected = np.stack([(width - 1) - pts[:, 0], pts[:, 1]], axis=1)
    return cv2.flip(image, 1), reflected[perm]


def mirrored(images: Iterable[np.ndarray], shapes: Iterable, permutation: Sequence[int] | None = None):
    """The mirror image of every ``(image, shape)`` pair, lazily: an iterator of ``(image, shape)``."""
    for image, shape in zip(images, shapes):
        yield mirror(image, shape, permutation)
