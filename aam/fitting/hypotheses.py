"""K fits running together on one level, and the bookkeeping of their steps.

Each iteration of a fit is a Gauss-Newton step of its update rule
(:mod:`.algorithms`), composed with the current warp. A step after which
the cost went up is taken back and retried at half the length (a simple
backtracking line search), so a fit never walks away from a better point;
a fit stops when its landmarks stop moving, when it diverges, or when it
circles its minimum. That bookkeeping is one compiled call per iteration
(:func:`advance_hypotheses`) on the arrays a :class:`Hypotheses` holds,
grouped into the named tuples below.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..texture_model import normalise_textures
from .algorithms import rms
from .hypotheses_loops import advance_hypotheses, all_finite, copy_into, copy_point, mean_distances

__all__ = ["Hypotheses", "Point", "Progress", "StepLimits", "Search", "step_limits", "advance_hypotheses",
           "mean_distances", "copy_into", "copy_point", "all_finite", "STATUS_NAMES", "DIVERGED"]

#: A step may raise the cost by 1% (appearance re-estimation) before it is taken back.
BACKTRACK_TOLERANCE = 0.01
#: A level also stops, on its best point, after STALL_PATIENCE costs in a row
#: none of which is STALL_GAIN (relative) below the best: it circles its minimum.
STALL_GAIN = 1e-3
STALL_PATIENCE = 3
MAX_COORDINATE = 10.0    # a step taking a shape coordinate beyond this many sigmas diverged
CLIP_COORDINATE = 4.0    # coordinates are clipped to +-this many sigmas

#: Hypothesis states, as the compiled step writes them (codes 0, 1, 2).
STATUS_NAMES = ("max_iter", "converged", "diverged")
DIVERGED = 2


class Point(NamedTuple):
    """A point of the search for each of K hypotheses."""

    shapes: np.ndarray    # (K, N, 2) float64, in the level's view
    c: np.ndarray         # (K, n) shape coordinates
    pose: np.ndarray      # (K, 4) (a, b, tx, ty)
    state: np.ndarray     # (K, S) the update rule's state (S = 0 for a stateless rule)


class Progress(NamedTuple):
    """Where each of K hypotheses stands in its search."""

    best_cost: np.ndarray     # (K,) lowest cost so far
    last_delta: np.ndarray    # (K, n_p) the step taken from the base point
    step_length: np.ndarray   # (K,) its length, halved on a rejected step
    status: np.ndarray        # (K,) int64: 0 running / max_iter, 1 converged, 2 diverged
    active: np.ndarray        # (K,) bool
    n_iter: np.ndarray        # (K,) int64
    costs: np.ndarray         # (K, max_iter) the cost at every iteration
    updated: np.ndarray       # (K,) bool: the last step moved the shape
    stalled: np.ndarray       # (K,) int64: costs in a row without a gain


class Search(NamedTuple):
    """The state :func:`advance_hypotheses` works on."""

    current: Point
    best: Point           # the lowest-cost point
    base: Point           # the last accepted point, the step taken from it
    progress: Progress


class StepLimits(NamedTuple):
    """The step rule's thresholds on one level (:func:`step_limits`)."""

    tolerance: float      # relative cost rise that takes a step back
    eps: float            # convergence: landmarks moved less than this (frame pixels)
    ref_scale: float      # the frame's scale
    max_coord: float      # divergence: a coordinate beyond this many sigmas
    clip: float           # coordinates are clipped to +-this
    gain: float           # relative gain over the best that resets the stall count
    patience: float       # costs in a row without that gain that end the level


def step_limits(eps: float, ref_scale: float) -> StepLimits:
    """The step rule's limits on a level whose frame has scale `ref_scale`."""
    return StepLimits(BACKTRACK_TOLERANCE, float(eps), float(ref_scale), MAX_COORDINATE, CLIP_COORDINATE,
                      STALL_GAIN, float(STALL_PATIENCE))


class Hypotheses:
    """K fits of one update rule running together on one level: shapes, coordinates, states.

    Parameters
    ----------
    algo : ProjectOut, Simultaneous or Alternating
        The update rule (with its level's data ``algo.d``).
    feat : ndarray
        The level's feature image.
    shapes : (K, N, 2) ndarray
        The starts, in the view's coordinates.
    c : (K, n') ndarray
        Their coordinates' warm start.
    max_iter : int
    """

    def __init__(self, algo, feat: np.ndarray, shapes: np.ndarray, c: np.ndarray, max_iter: int = 0):
        d = algo.d
        self.algo, self.feat = algo, feat
        c, pose = d.project_shape(shapes, c)
        shapes = d.shape_of(c, pose)
        self.textures = normalise_textures(d.warp.sample_shapes(feat, shapes))
        self.fresh = np.ones(len(shapes), bool)          # textures[k] is what shapes[k] samples
        start = algo.start(self.textures)
        self.stateful = start is not None
        k = len(shapes)
        # a stateless rule gets an empty state, so the compiled step has one form
        state = np.ascontiguousarray(start, dtype=np.float64) if self.stateful else np.zeros((k, 0))
        current = Point(shapes, c, pose, state)
        progress = Progress(np.full(k, np.inf), np.zeros((k, d.n_params)), np.ones(k), np.zeros(k, np.int64),
                            np.ones(k, bool), np.zeros(k, np.int64), np.zeros((k, max(max_iter, 1))),
                            np.zeros(k, bool), np.zeros(k, np.int64))
        self.search = Search(current, Point(*(a.copy() for a in current)), Point(*(a.copy() for a in current)),
                             progress)
        self.history = [[] for _ in range(k)]
        self.labels = np.zeros(k, np.int64)              # each one's group (the start it came from)

    # -- views of the state ----------------------------------------------------
    @property
    def shapes(self) -> np.ndarray:
        return self.search.current.shapes

    @property
    def c(self) -> np.ndarray:
        return self.search.current.c

    @property
    def status(self) -> np.ndarray:
        return self.search.progress.status

    @property
    def active(self) -> np.ndarray:
        return self.search.progress.active

    @property
    def n_iter(self) -> np.ndarray:
        return self.search.progress.n_iter

    @property
    def costs(self) -> list[list[float]]:
        """Each hypothesis' cost per iteration so far."""
        p = self.search.progress
        return [list(row[:n]) for row, n in zip(p.costs, p.n_iter)]

    def is_diverged(self) -> np.ndarray:
        return self.status == DIVERGED

    # -- iterating -------------------------------------------------------------
    def step(self, eps: float, to_image=None):
        """One iteration of every active hypothesis; `eps` in this level's frame pixels.

        `to_image` maps a shape of the view to the image, to record the
        history (None: no history).
        """
        algo, d = self.algo, self.algo.d
        cur, progress = self.search.current, self.search.progress
        idx = np.flatnonzero(progress.active)
        every = len(idx) == len(progress.active)
        textures = self.textures if every else self.textures[idx]
        c = cur.c if every else cur.c[idx]
        state = (cur.state if every else cur.state[idx]) if self.stateful else None
        delta, cost, state = algo.step(textures, c, state)
        new_state = np.ascontiguousarray(state, dtype=np.float64) if self.stateful else cur.state[:len(idx)]
        advance_hypotheses(idx, np.ascontiguousarray(cost, dtype=np.float64),
                           np.ascontiguousarray(delta, dtype=np.float64), new_state, self.search,
                           step_limits(eps, d.ref_scale), d.geometry)
        if to_image is not None:
            for i in idx[progress.updated[idx]]:
                self.history[i].append(to_image(cur.shapes[i]))
        self.fresh[idx] = False
        self._resample(np.flatnonzero(progress.active))

    def _resample(self, which):
        """Sample the textures of hypotheses `which` (indices) at their shapes."""
        d = self.algo.d
        shapes = self.search.current.shapes
        if len(which) == len(shapes):
            self.textures = normalise_textures(d.warp.sample_shapes(self.feat, shapes))
        elif len(which):
            self.textures[which] = normalise_textures(d.warp.sample_shapes(self.feat, shapes[which]))
        self.fresh[which] = True

    def settle(self) -> np.ndarray:
        """End the level on each hypothesis' lowest-cost point (the last step is not yet evaluated);
        the costs there."""
        cost, _ = self.residuals()
        best_cost = self.search.progress.best_cost
        back = np.flatnonzero(cost > best_cost)
        if len(back):
            for now, best in zip(self.search.current, self.search.best):
                now[back] = best[back]
            self.fresh[back] = False
        return np.minimum(cost, best_cost)

    def residuals(self) -> tuple[np.ndarray, np.ndarray]:
        """RMS residual of each hypothesis after the appearance model's best fit, and that appearance."""
        d = self.algo.d
        self._resample(np.flatnonzero(~self.fresh))
        tex = self.textures
        b = self.algo.appearance(tex, self.search.current.state if self.stateful else None)
        r = tex - d.template - b.astype(np.float32) @ d.A
        return rms(r), b

    def keep(self, which) -> None:
        """Drop every hypothesis but `which` (indices)."""
        which = np.asarray(which)

        def pick(group):
            return type(group)(*(np.ascontiguousarray(a[which]) for a in group))

        s = self.search
        self.search = Search(pick(s.current), pick(s.best), pick(s.base), pick(s.progress))
        self.textures = np.ascontiguousarray(self.textures[which])
        self.fresh = np.ascontiguousarray(self.fresh[which])
        self.history = [self.history[i] for i in which]
        self.labels = self.labels[which]
