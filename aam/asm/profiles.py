"""Gray-level profiles across a shape's boundary: which landmarks have them, and how they are read.

Every landmark on a contour has one *profile row*: the gray levels sampled
along its normal (the normal of the chord between its neighbours on the
contour; the end of an open contour takes the chord to its one neighbour;
a landmark on several contours takes the first). A landmark on no contour
(or on a contour of length 1) has no boundary direction: it gets *two*
rows, one along the model frame's x axis and one along its y axis (both
turned with the current pose), searched independently, so it moves in 2-D.

A profile is the derivative of the samples, divided by the sum of its
absolute values (so lighting gain and offset drop out). Samples are taken
at half-integer offsets ``t = j - m - 1/2`` (``j = 0..2m+1``) so that the
``2m + 1`` derivatives are centred exactly on offsets ``-m..m``; a strip of
``2(k + m) + 2`` samples gives the ``2k + 1`` candidate profiles of a search
over offsets ``-k..k``.

Points are ``(N, 2)`` arrays; a normal is a unit ``(x, y)`` row.

Examples
--------
>>> rows = profile_rows([((0, 1, 2), False)], 4)          # point 3 is on no contour
>>> rows["point"].tolist(), rows["isolated"].tolist()
([0, 1, 2, 3, 3], [3])
>>> step = np.array([[5.0, 5, 5, 9, 9, 9, 9]])
>>> normalised_profiles(step, 3)[0, 1].tolist()           # the window centred on the step
[0.0, 1.0, 0.0]
"""

from __future__ import annotations

import functools

import numpy as np

from ..landmarks.contours import validate_contours
from .profiles_loops import bilinear_replicated, row_normals, sample_strips

__all__ = ["profile_rows", "normalised_profiles", "sample_profiles", "row_normals", "sample_strips",
           "bilinear_replicated", "TINY"]

#: Below this, a norm or a length counts as zero.
TINY = 1e-9


def profile_rows(contours, n_points: int) -> dict:
    """How landmarks map onto profile rows.

    Parameters
    ----------
    contours : list of (indices, closed)
    n_points : int

    Returns
    -------
    dict
        ``point`` (R,) the landmark of each row; ``prev``, ``next`` (Nc,) the
        neighbours whose chord gives the normal of the first ``Nc`` rows
        (contour points, in point order); ``isolated`` (Ni,) the landmarks on
        no contour, whose rows ``Nc .. Nc+Ni-1`` look along the model x axis
        and ``Nc+Ni .. R-1`` along its y axis.
    """
    contours = validate_contours(contours, n_points)
    prev = np.full(n_points, -1)
    nxt = np.full(n_points, -1)
    for idx, closed in contours:
        n = len(idx)
        if n < 2:
            continue
        closed = closed and n >= 3
        for j, p in enumerate(idx):
            if prev[p] >= 0:            # already on an earlier contour
                continue
            prev[p] = idx[j - 1] if (j > 0 or closed) else p
            nxt[p] = idx[(j + 1) % n] if (j < n - 1 or closed) else p
    on = np.flatnonzero(prev >= 0)
    iso = np.flatnonzero(prev < 0)
    return {"point": np.concatenate([on, iso, iso]).astype(np.intp), "prev": prev[on].astype(np.intp),
            "next": nxt[on].astype(np.intp), "isolated": iso.astype(np.intp)}


@functools.lru_cache(maxsize=64)
def _window_index(n_win, length):
    return np.arange(n_win)[:, None] + np.arange(length)


def normalised_profiles(samples: np.ndarray, length: int) -> np.ndarray:
    """Normalised derivative profiles from strips of samples.

    Parameters
    ----------
    samples : (R, S) array
        Gray levels along each row's direction, one pixel apart.
    length : int
        Derivatives per profile (`profile_length`).

    Returns
    -------
    (R, S - length, length) ndarray
        Every window of `length` consecutive derivatives ``g[j+1] - g[j]``,
        divided by the sum of its absolute values (zero for a flat window).
    """
    samples = np.asarray(samples, dtype=np.float64)
    g = samples[:, 1:] - samples[:, :-1]
    win = g[:, _window_index(g.shape[1] - length + 1, length)]
    norm = np.abs(win).sum(axis=2, keepdims=True)
    return win / np.maximum(norm, TINY)


def sample_profiles(image: np.ndarray, points: np.ndarray, rotation: np.ndarray, rows: dict, k: int,
                    length: int) -> tuple[np.ndarray, np.ndarray]:
    """Normalised derivative profiles at offsets ``-k..k`` of every row.

    Parameters
    ----------
    image : (H, W) float32
    points : (N, 2) ndarray
        Landmarks on `image`.
    rotation : (2,) ndarray
        Unit ``(cos, sin)`` of the pose's rotation (the isolated points' axes).
    rows : dict
        From :func:`profile_rows`.
    k : int
        Search offsets ``-k..k``.
    length : int
        Derivatives per profile.

    Returns
    -------
    profiles : (R, 2k+1, length) ndarray
    normals : (R, 2) ndarray
        Unit sampling direction of each row.
    """
    points = np.ascontiguousarray(points, dtype=np.float64)
    normals = row_normals(points, np.ascontiguousarray(rotation, dtype=np.float64), rows["point"], rows["prev"],
                          rows["next"], len(rows["isolated"]))
    # samples at half-integer offsets -half+1/2 .. half-1/2: the derivatives fall on integers
    samples = sample_strips(image, np.ascontiguousarray(points[rows["point"]]), normals, k + (length + 1) // 2)
    return normalised_profiles(samples, length), normals
