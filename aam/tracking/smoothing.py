"""Smoothing tracked landmarks without lag: the One-Euro filter (Casiez, Roussel & Vogel, CHI 2012).

A :class:`OneEuroFilter` is a first-order low-pass filter whose cutoff rises
with the speed of the signal: slow movements (jitter) are smoothed
strongly, fast ones pass with little lag. A :class:`LandmarkSmoother`
filters a face's similarity pose and its pose-normalised shape apart, so
the whole face follows fast head motion while the landmarks' jitter is
removed.

Examples
--------
>>> smoother = LandmarkSmoother(freq=25.0)
>>> square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
>>> first = smoother(square)
>>> moved = smoother(square + [3.0, 0.0])                 # the face moves 3 px right
>>> bool(0 < moved[:, 0].mean() - first[:, 0].mean() <= 3.0)
True
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError, ParameterTypeError, ShapeError
from ..geometry import apply_similarity, fit_similarity, invert_similarity, similarity_scale
from ..validation import as_count, as_number, as_points, as_positive

__all__ = ["OneEuroFilter", "LandmarkSmoother", "make_smoother"]


class OneEuroFilter:
    """The One-Euro filter (Casiez, Roussel & Vogel, CHI 2012) on a point set.

    A first-order low-pass filter whose cutoff rises with the speed of the
    signal: slow movements (jitter) are smoothed strongly, fast ones pass
    with little lag. Each coordinate is filtered independently.

    Parameters
    ----------
    freq : float
        Frame rate in Hz.
    min_cutoff : float
        Cutoff (Hz) at rest: lower smooths more.
    beta : float
        How fast the cutoff rises with speed (per pixel per second): higher
        lags less on fast motion.
    d_cutoff : float
        Cutoff (Hz) of the speed estimate.

    Examples
    --------
    >>> f = OneEuroFilter(freq=25.0)
    >>> f(np.zeros((2, 2))).shape
    (2, 2)
    """

    def __init__(self, freq: float = 25.0, min_cutoff: float = 1.0, beta: float = 0.05, d_cutoff: float = 1.0):
        self.freq, self.min_cutoff = as_positive(freq, "freq"), as_positive(min_cutoff, "min_cutoff")
        self.beta, self.d_cutoff = as_number(beta, "beta", 0.0), as_positive(d_cutoff, "d_cutoff")
        self.reset()

    def reset(self) -> None:
        """Forget the past: the next value passes unfiltered."""
        self._x = None
        self._dx = None

    def _alpha(self, cutoff):
        tau = 1.0 / (2.0 * math.pi * cutoff)
        return 1.0 / (1.0 + tau * self.freq)

    def __call__(self, x, gap: int = 1) -> np.ndarray:
        """Filter the next value `x` (an array of the first one's shape, finite); `gap` frames since the last one."""
        gap = as_count(gap, "gap", minimum=1)
        try:
            x = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise ShapeError(f"x: expected numbers, got {x!r:.80}") from None
        if not np.all(np.isfinite(x)):
            raise ShapeError("x: contains NaN or inf")
        if self._x is None:
            self._x, self._dx = x.copy(), np.zeros_like(x)
            return x.copy()
        if x.shape != self._x.shape:
            raise ShapeError(f"x: of shape {x.shape}, the filter's values are {self._x.shape} (reset it first)")
        dt_freq = self.freq / gap
        dx = (x - self._x) * dt_freq
        a_d = 1.0 / (1.0 + dt_freq / (2.0 * math.pi * self.d_cutoff))
        self._dx = a_d * dx + (1.0 - a_d) * self._dx
        cutoff = self.min_cutoff + self.beta * np.abs(self._dx)
        a = 1.0 / (1.0 + dt_freq / (2.0 * math.pi * cutoff))
        self._x = a * x + (1.0 - a) * self._x
        return self._x.copy()


class LandmarkSmoother:
    """One-Euro smoothing of landmarks, with the face's motion filtered apart.

    Each shape is split into a similarity pose (centroid, scale and
    rotation, relative to the first shape after a reset) and the shape in
    that pose-normalised frame; each part has its own :class:`OneEuroFilter`.
    Filtering the coordinates directly would make the whole face lag behind
    when it moves; here the pose filter follows fast head motion while the
    shape filter removes the landmarks' jitter.

    Parameters
    ----------
    freq : float
        Frame rate (Hz).
    min_cutoff, beta : float
        Of the shape filter (pixels of the reference shape).
    pose_min_cutoff, pose_beta : float
        Of the pose filter (the scale and rotation in pixels at the face's size).
        ``pose_beta=3``: on a synthetic sweep of up to 38 pixels a frame the
        smoothed face lags 0.2 pixels behind (0.55 with 1, 1.6 with 0.3)
        and leaves the same jitter on still frames as 1 does
        (``benchmarks/tracking_recovery.py``, part c).
    d_cutoff : float

    Examples
    --------
    >>> s = LandmarkSmoother()
    >>> s(np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])).shape
    (3, 2)
    """

    def __init__(self, freq: float = 25.0, min_cutoff: float = 1.0, beta: float = 0.2, pose_min_cutoff: float = 1.0,
                 pose_beta: float = 3.0, d_cutoff: float = 1.0):
        self.shape_filter = OneEuroFilter(freq, min_cutoff, beta, d_cutoff)
        self.pose_filter = OneEuroFilter(freq, pose_min_cutoff, pose_beta, d_cutoff)
        self.reset()

    def reset(self) -> None:
        """Forget the past (after a loss or a jump)."""
        self._ref = None
        self.shape_filter.reset()
        self.pose_filter.reset()

    def __call__(self, points, gap: int = 1) -> np.ndarray:
        """The smoothed version of the next `points` (as many as the first ones); `gap` frames since the last call."""
        pts = as_points(points, name="points")
        gap = as_count(gap, "gap", minimum=1)
        if self._ref is not None and len(pts) != len(self._ref):
            raise ShapeError(f"points: {len(pts)} points, the smoother follows {len(self._ref)} (reset it first)")
        if self._ref is None:
            self._ref = pts - pts.mean(axis=0)
            self._size = max(float(np.sqrt(np.mean(np.sum(self._ref ** 2, axis=1)))), 1e-9)
        if self._size <= 1e-9:                       # a collapsed first shape: nothing to normalise by
            return pts.copy()
        pose = fit_similarity(self._ref, pts)           # the reference frame -> these points
        if similarity_scale(pose) < 1e-12:
            return pts.copy()
        local = self.shape_filter(apply_similarity(pts, invert_similarity(pose)), gap=gap)
        # the pose's filter state: rotation-scale at the face's size, and the points' centroid
        a, b, cx, cy = self.pose_filter(np.array([pose[0] * self._size, pose[1] * self._size,
                                                  *pts.mean(axis=0)]), gap=gap)
        return apply_similarity(local - self._ref.mean(axis=0), (a / self._size, b / self._size, cx, cy))


def make_smoother(smoothing, freq: float = 25.0) -> LandmarkSmoother | OneEuroFilter | None:
    """The smoother a :class:`~aam.tracking.Tracker`'s `smoothing` option asks for.

    None or False: none; ``"one_euro"``: a :class:`LandmarkSmoother` at `freq`;
    a dict: its parameters (``kind`` ``"one_euro"``); a filter: itself.
    """
    if smoothing is None or smoothing is False:
        return None
    if isinstance(smoothing, (OneEuroFilter, LandmarkSmoother)):
        return smoothing
    if isinstance(smoothing, str):
        if smoothing != "one_euro":
            raise ParameterError(f"smoothing: unknown {smoothing!r}; use None or 'one_euro'")
        return LandmarkSmoother(freq=freq)
    if isinstance(smoothing, dict):
        opts = dict(smoothing)
        kind = opts.pop("kind", "one_euro")
        if kind != "one_euro":
            raise ParameterError(f"smoothing: unknown kind {kind!r}; use 'one_euro'")
        opts.setdefault("freq", freq)
        try:
            return LandmarkSmoother(**opts)
        except TypeError as exc:
            raise ParameterTypeError(f"smoothing: {exc}") from None
    raise ParameterTypeError(f"smoothing: expected None, 'one_euro', a dict of its parameters or a LandmarkSmoother, "
                             f"got {type(smoothing).__name__}")
