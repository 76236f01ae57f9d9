"""The Active Shape Model search: profile search, shape fit, coarse to fine.

Search (Cootes, Taylor, Cooper & Graham 1995, as refined in Cootes & Taylor's
technical report): at each offset ``d = -k..k`` along a landmark's normal
the profile ``g_d`` is compared with the model by the Mahalanobis distance
``f(d) = (g_d - g_mean)^T S^-1 (g_d - g_mean)``; every landmark moves to its
best offset (refined to a fraction of a pixel by a parabola), then the
shape model is fitted to the moved points: the pose weighted by match
quality ``1 / (1 + f / L)``, the coordinates as the MAP estimate under a
Gaussian prior (landmark noise of the model's `noise` pixels^2 of the
level), and then pulled back into the plausible region ``sum c_k^2 <=
chi2_K(quantile)`` (a Mahalanobis bound, not a per-mode box); coarse to
fine, each level until fewer than 10% of the landmarks want to move by more
than half the search range, or the shape stops moving.

An iteration does little arithmetic (a few hundred short profiles and a
shape projection) but, written with numpy, needs some seventy array calls,
whose overheads made up most of its time; its loops are compiled
(:mod:`aam.asm.search_loops`, built at install time): :func:`search` (where
each landmark wants to go), :func:`fit_shape` (the plausible shape
explaining that) and :func:`search_level` (their iterations on one pyramid
level). :class:`ASMFitter` holds the hypotheses and the
coarse-to-fine loop. Points are ``(N, 2)`` arrays, poses ``(a, b, tx, ty)``
(:mod:`aam.geometry`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import NamedTuple

import cv2
import numpy as np

from ..boxes import detected_faces
from ..errors import ParameterError, ParameterTypeError
from ..fitting.criteria import check_history_size, parse_criteria
from ..fitting.result import FitResult
from ..geometry import apply_similarity, fit_weighted_similarity
from ..landmarks import default_contours
from ..validation import as_bool, as_count, as_points, check_image, check_on_image, on_image, per_level_counts
from .profiles import profile_rows
from .pyramid import crop_pyramid
from .search_loops import fit_shape, model_points, search, search_level

__all__ = ["ASMFitter", "SearchView", "Hypothesis", "search", "fit_shape", "model_points", "search_level", "STATUS_NAMES",
           "DEFAULT_ASM_CRITERIA", "FIRST_MODE_STARTS", "MAX_ITER", "CONVERGED", "DIVERGED"]

#: Per level: at most 10 iterations, or stop when the mean landmark motion is
#: below 0.2 pixels of that level.
DEFAULT_ASM_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 10, 0.2)
#: First shape coordinates (sigma units) of the hypotheses a box fit starts from, in
#: order; the fit takes the first `n_starts` (3 by default: on IMM, cross-validated in
#: the training persons, 5 cut the error a little more, 0.0369 -> 0.0348, but not on
#: the test persons, at 40% more time).
FIRST_MODE_STARTS = (0.0, -1.5, 1.5, -3.0, 3.0)

#: Status codes of :func:`search_level`, and the names FitResult uses for them.
MAX_ITER, CONVERGED, DIVERGED = 0, 1, 2
STATUS_NAMES = ("max_iter", "converged", "diverged")


class ASMFitter:
    """Fits an :class:`~aam.ASM` to images: the hypotheses and the coarse-to-fine search.

    Parameters
    ----------
    asm : aam.ASM
    n_shape : int or sequence of int, optional
        At most this many shape modes per level (coarse to fine); by default
        the model's ``meta["n_shape"]``, else all.

    Examples
    --------
    >>> data = aam.load_dataset("data/synthetic/train")
    >>> asm = aam.ASM.train(data.images[:20], data.shapes[:20])
    >>> image, truth = data[0]
    >>> result = ASMFitter(asm).fit(image, box=aam.evaluation.bounding_box(truth))
    >>> result.method, bool(result.error(truth) < 0.05)
    ('asm', True)
    """

    def __init__(self, asm, *, n_shape=None):
        if getattr(asm, "kind", None) != "ASM":
            raise ParameterTypeError(f"asm: expected an aam.ASM, got {type(asm).__name__}")
        self.model = asm
        sm = asm.shape_model
        n = sm.n_points
        if n_shape is None:
            n_shape = asm.meta.get("n_shape")
        self.caps = per_level_counts(n_shape, asm.n_levels, sm.n_modes, "n_shape")
        rows = profile_rows(asm.contours or default_contours(n), n)
        self._rows = (rows["point"], rows["prev"], rows["next"], len(rows["isolated"]))
        self._mean = np.ascontiguousarray(sm.mean, dtype=np.float64)
        self._modes = np.ascontiguousarray(sm.pca.components, dtype=np.float64)   # (K, 2N) orthonormal
        self._sigmas = np.ascontiguousarray(sm.sigmas, dtype=np.float64)

    def __repr__(self):
        return f"ASMFitter(n_shape={self.caps})"

    def residual_range(self) -> tuple[float, float]:
        """``(0, inf)``: an ASM's residual (a profile distance) has no scale of good and unrelated fits."""
        return 0.0, float("inf")

    def fit(self, image: np.ndarray, *, box=None, initial_shape=None, criteria=None, n_starts: int | None = None,
            regress: bool | None = None, keep_history: bool = True) -> FitResult:
        """Search the image for the shape, coarse to fine.

        Parameters
        ----------
        image : ndarray
            Gray or BGR, as OpenCV loads it.
        box : (x, y, w, h), optional
            Landmark-box-like face box; the search starts from
            :meth:`aam.ASM.start_shapes` in it. With neither `box` nor
            `initial_shape`, the box of the largest face detected
            (:func:`aam.boxes.detected_faces`).
        initial_shape : (N, 2) array_like, optional
            Start from these landmarks instead (projected onto the model; a
            single hypothesis).
        criteria : (type, max_iter, eps), optional
            OpenCV-style termination per level. A level also stops when
            fewer than 10% of the landmarks want to move by more than half
            the search range (Cootes et al.). `eps`: mean landmark motion in
            pixels of the level. Default :data:`DEFAULT_ASM_CRITERIA`.
        n_starts : int, 1 to 5
            Hypotheses from a box (default 3). Each is searched on the
            coarsest level, and the one whose profiles match best there goes
            on alone.
        regress : bool, optional
            An ASM has no start regression: True is refused.
        keep_history : bool
            Record the landmarks after every iteration (of the hypothesis kept).

        Returns
        -------
        FitResult
            ``params["appearance"]`` is empty; ``residual`` is the mean profile
            Mahalanobis distance at the final shape (finest level); ``status`` is
            ``"diverged"`` when it ended with less than a quarter of its landmarks on the image.

        Raises
        ------
        FitError
            When less than a quarter of the start lies on the image (naming the box and the image size),
            or, without a box, when no face is detected.
        """
        t_start = time.perf_counter()
        asm = self.model
        n_starts = 3 if n_starts is None else as_count(n_starts, "n_starts", 1, len(FIRST_MODE_STARTS))
        if regress is not None and as_bool(regress, "regress"):
            raise ParameterError("regress: an ASM has no start regression")
        keep_history = as_bool(keep_history, "keep_history")
        max_iter, eps = parse_criteria(criteria, DEFAULT_ASM_CRITERIA)
        check_history_size(max_iter, 1, asm.n_points)
        check_image(image)
        if initial_shape is not None:
            start = as_points(initial_shape, n_points=asm.n_points, name="initial_shape", spread=True)
            starts = [start]
        else:
            if box is None:
                box = detected_faces(asm, image)[0][0]
            starts = asm.start_shapes(box, n_starts)
            start = starts[0]
        check_on_image(start, image.shape, None if initial_shape is not None else box)
        view = self._view(image, start)
        hypotheses = [self._hypothesis(s0, view, i, initial_shape is not None, keep_history)
                      for i, s0 in enumerate(starts)]
        h = self._search(hypotheses, view, max_iter, eps, keep_history)
        return self._result(h, view, start, image.shape, t_start)

    def _view(self, image, start):
        """The pyramid the search runs on: the face cropped and scaled to the model's reference scale."""
        asm = self.model
        n_levels, k, L = asm.n_levels, asm.search_length, asm.profile_length
        a0, b0, _, _ = fit_weighted_similarity(self._mean, start, np.full(asm.n_points, 1.0 / asm.n_points))
        f = asm.reference_scale / np.hypot(a0, b0)
        half = k + (L + 1) // 2
        # room for the coarsest level's strips; beyond half their reach the edge is replicated,
        # which cost no accuracy (IMM, cross-validated) and saves reading most of a large image
        pad = 0.15 * np.ptp(start, axis=0).max() + 0.5 * (half + 2) * 2 ** (n_levels - 1) / f
        return SearchView(*crop_pyramid(image, start, f, pad, n_levels))

    def _hypothesis(self, s0, view, index, from_shape, keep_history):
        """The hypothesis of start `s0` (the `index`-th) on the coarsest level: the model fitted to the start
        (`from_shape`), or the mean moved along the first mode (:data:`FIRST_MODE_STARTS`) put on the start."""
        mean, modes, sig = self._mean, self._modes, self._sigmas
        n = len(mean)
        uniform = np.full(n, 1.0 / n)
        x0 = np.ascontiguousarray((s0 * view.scale + view.shift) / 2 ** (len(view.pyramid) - 1))
        if from_shape:
            c, pose, points = fit_shape(x0, uniform, np.zeros(len(sig)), mean, modes, sig, 1.0 / sig,
                                        self.model.shape_bound, 5)
        else:
            c = np.zeros(len(sig))
            c[:1] = FIRST_MODE_STARTS[index]
            model = model_points(mean, modes, sig, c)
            pose = np.array(fit_weighted_similarity(model, x0, uniform))
            points = apply_similarity(model, pose)
        return Hypothesis(c, pose, points, history=[s0.copy()] if keep_history else [])

    def _search(self, hypotheses, view, max_iter, eps, keep_history):
        """Every level, coarse to fine; after the coarsest, the hypothesis whose profiles match best
        (mean Mahalanobis distance, last iteration) goes on alone. Returns it."""
        top = len(view.pyramid) - 1
        path, costs = np.empty((max_iter, self.model.n_points, 2)), np.empty(max_iter)
        for lv in range(top, -1, -1):
            for h in hypotheses:
                self._run_level(h, view, lv, max_iter, eps, path, costs, keep_history)
            if len(hypotheses) > 1:
                score = [h.costs[-1] if h.status != "diverged" else np.inf for h in hypotheses]
                hypotheses = [hypotheses[int(np.argmin(score))]]
            if hypotheses[0].status == "diverged":
                break
            if lv > 0:
                for h in hypotheses:
                    h.pose, h.points = 2.0 * h.pose, 2.0 * h.points
        return hypotheses[0]

    def _run_level(self, h, view, lv, max_iter, eps, path, costs, keep_history):
        """Iterate hypothesis `h` on level `lv` (:func:`search_level`), recording its costs and history."""
        asm, sig = self.model, self._sigmas
        cap = self.caps[len(view.pyramid) - 1 - lv]
        rho = asm.noise * (2 ** lv / asm.reference_scale) ** 2
        shrink = sig[:cap] / (sig[:cap] ** 2 + rho)
        c = h.c[:cap].copy() if cap <= len(h.c) else np.concatenate([h.c, np.zeros(cap - len(h.c))])
        scale_range = np.array([0.125, 8.0]) * asm.reference_scale / 2 ** lv
        point, prev, nxt, n_iso = self._rows
        h.c, h.pose, h.points, it_done, status = search_level(
            view.pyramid[lv], h.points, c, h.pose, point, prev, nxt, n_iso, asm.search_length,
            asm.profile_means[lv], asm.profile_icovs[lv], self._mean, self._modes[:cap], sig[:cap], shrink,
            asm.shape_bound, max_iter, eps, scale_range, path, costs)
        h.status = STATUS_NAMES[status]
        h.n_iter.append(it_done)
        h.costs.extend(costs[:it_done].tolist())
        if keep_history:
            done = it_done - (status == DIVERGED)
            h.history.extend(view.to_image(p, lv) for p in path[:done])

    def _result(self, h, view, start, image_shape, t_start):
        """The :class:`FitResult` of the hypothesis `h`, in image coordinates (diverged when it left the image)."""
        asm, n = self.model, self.model.n_points
        lv = len(view.pyramid) - len(h.n_iter)               # the finest level reached
        point, prev, nxt, n_iso = self._rows
        # residual: the mean profile Mahalanobis distance of staying put, at the final shape
        residual, _ = search(view.pyramid[lv], h.points, _rotation(h.pose), point, prev, nxt, n_iso,
                             asm.search_length, asm.profile_means[lv], asm.profile_icovs[lv], np.empty((n, 2)),
                             np.empty(n))
        c_full = np.zeros(asm.shape_model.n_modes)
        c_full[:len(h.c)] = h.c
        s = 2 ** lv / view.scale
        t_img = (h.pose[2:] * 2 ** lv - view.shift) / view.scale
        pose_img = np.array([h.pose[0] * s, h.pose[1] * s, t_img[0], t_img[1]])
        points = view.to_image(h.points, lv)           # = the instance of c_full under pose_img
        if not (h.status == "diverged" or on_image(points, image_shape)):
            h.status = "diverged"           # it left the image: nothing there can confirm it
        return FitResult(
            points=points,
            initial_points=start,
            history=h.history,
            costs=np.array(h.costs),
            params={"shape": c_full, "appearance": np.zeros(0), "pose": pose_img},
            n_iter=h.n_iter,
            converged=h.status == "converged",
            status=h.status,
            time_ms=1e3 * (time.perf_counter() - t_start),
            mahalanobis=float(np.sqrt(c_full @ c_full)),
            residual=residual,
            method="asm",
        )


class SearchView(NamedTuple):
    """The image an ASM search runs on (:func:`aam.asm.pyramid.crop_pyramid`)."""

    pyramid: list             # (H, W) float32 per level, finest first
    scale: float
    shift: np.ndarray         # image point p is at (p * scale + shift) / 2**l on level l

    def to_image(self, points: np.ndarray, lv: int) -> np.ndarray:
        """Points of level `lv` in the image's coordinates."""
        return (points * 2 ** lv - self.shift) / self.scale


@dataclass
class Hypothesis:
    """One hypothesis of an ASM search: its state on the current level and its record."""

    c: np.ndarray
    pose: np.ndarray
    points: np.ndarray
    costs: list = field(default_factory=list)
    n_iter: list = field(default_factory=list)
    status: str = "max_iter"
    history: list = field(default_factory=list)


def _rotation(pose):
    """Unit ``(cos, sin)`` of a pose's rotation."""
    return pose[:2] / np.hypot(pose[0], pose[1])
