"""The tracker: fit each frame from the last one, say when the face is lost, find it again.

A :class:`Tracker` starts from a face detector's box (or a given box or
shape) with a full multi-start fit, then fits each next frame from the
previous landmarks moved by the face's recent motion (a constant-velocity
prediction of its similarity pose, :mod:`.motion`), with one start, one
resolution level and a couple of iterations -- a fraction of the cost of a
fit from a box.

Loss is detected from the plausibility of each fit: the RMS texture
residual (``FitResult.residual``, large where the image is unlike a face)
and the shape's Mahalanobis distance are compared with thresholds that
:func:`~aam.tracking.calibrate_tracking` measures on training images
(stored in ``model.meta["tracking"]`` and saved with the model) or, without
them, derived from the model's own texture statistics. A lost face is
re-acquired with the detector and a full fit, which must itself pass the
plausibility test before the tracker reports ``"reacquired"``; meanwhile it
reports ``"lost"`` and no points rather than fitting garbage.

The tracker works with any :class:`~aam.fitting.protocol.LandmarkModel`
(an AAM or an ASM) through its fitters.

Examples
--------
>>> video = aam.synthetic.make_video(6, seed=0)
>>> images, shapes = aam.synthetic.make_dataset(20, seed=1, image_size=video.image_size)
>>> model = aam.AAM.train(images, shapes, detector=False, start_regression={"n_samples": 2})
>>> tracker = Tracker(model, box_kind="landmarks")
>>> tracker.start(box=aam.evaluation.bounding_box(video.points[0]))
>>> results = [tracker.update(frame) for frame in video.frames]
>>> [r.state for r in results][:3]
['reacquired', 'tracking', 'tracking']
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..boxes import detector_name
from ..detection import DEFAULT_DETECTOR, detect_faces
from ..errors import FitError, ParameterError, ParameterTypeError
from ..fitting.criteria import parse_criteria
from ..fitting.fitter import fitter_settings
from ..fitting.protocol import MODEL_KINDS, LandmarkModel, check_calibration
from ..limits import MAX_STARTS
from ..shape_model import chi_bound
from ..validation import as_choice, as_count, as_number, as_points, as_positive, check_image
from .motion import predict_shape
from .smoothing import make_smoother

__all__ = ["Tracker", "TrackResult", "STATES", "DEFAULT_TRACK_CRITERIA", "TRACKING_FRAME_PIXELS",
           "default_track_levels"]

#: The states of :class:`TrackResult` (``"missing"``: the frame could not be decoded).
STATES = ("tracking", "lost", "reacquired", "missing")

#: Frame-to-frame fit: iterations per level and the stop threshold (reference-frame pixels).
DEFAULT_TRACK_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 3, 0.2)


@dataclass
class TrackResult:
    """What the tracker says about one frame.

    Attributes
    ----------
    frame_index : int
        0-based index of the frame since :meth:`Tracker.start` / :meth:`Tracker.reset`.
    state : str
        ``"tracking"`` (fitted from the previous frame), ``"reacquired"``
        (found again by the detector after a loss, or at the start),
        ``"lost"`` (no plausible face: `points` is None) or ``"missing"``
        (the frame could not be decoded).
    points : (N, 2) ndarray or None
        Landmarks (smoothed when the tracker smooths), 0-based pixels.
    quality : float
        Plausibility score in [0, 1]: 1 at the calibrated typical residual,
        0.5 at the loss threshold, 0 well beyond it; NaN when nothing was fitted.
    residual, mahalanobis : float
        Of the last fit on this frame (NaN when none).
    time_ms : float
        Time spent in :meth:`Tracker.update` on this frame.
    fit_ms : float
        Of which in model fits and detection.
    raw_points : (N, 2) ndarray or None
        The fit before smoothing.
    """

    frame_index: int
    state: str
    points: object = None
    quality: float = float("nan")
    residual: float = float("nan")
    mahalanobis: float = float("nan")
    time_ms: float = 0.0
    fit_ms: float = 0.0
    raw_points: object = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """True when the frame has landmarks."""
        return self.points is not None


#: The frame-to-frame fit of an AAM uses, by default, its finest level of at
#: most this many frame pixels (the finest of the default models, the middle
#: one of 10,000-pixel three-level models): on synthetic faces and LFPW it
#: tracks as accurately as a 10,000-pixel frame at a quarter of the work.
TRACKING_FRAME_PIXELS = 4000


def default_track_levels(model) -> tuple:
    """The levels of an AAM the frame-to-frame fit uses by default (see :data:`TRACKING_FRAME_PIXELS`)."""
    small = [i for i, lv in enumerate(model.levels) if lv.warp.n_pixels <= TRACKING_FRAME_PIXELS]
    return (small[-1] if small else 0,)


def _config_key(levels, method, n_shape, n_appearance, criteria):
    return {"levels": None if levels is None else list(levels), "method": method,
            "n_shape": None if n_shape is None else int(n_shape),
            "n_appearance": None if n_appearance is None else int(n_appearance),
            "max_iter": int(criteria[1])}


def _default_thresholds(model, fitter):
    """Thresholds from the model alone, when no calibration is stored.

    Residual: 60 % of the way from a good fit's typical residual to that of
    a texture unrelated to the model (:meth:`aam.fitting.Fitter.residual_range`;
    infinite for an ASM, whose residual has no such scale). Mahalanobis: 1.5
    times the 99.9 % chi bound.
    """
    maha = 1.5 * chi_bound(0.999, int(model.shape_model.n_modes))
    good, bad = fitter.residual_range()
    threshold = good + 0.6 * (bad - good) if np.isfinite(bad) else float("inf")
    return {"residual": threshold, "residual_typical": good, "mahalanobis": maha, "source": "default"}


class Tracker:
    """Track a face's landmarks from frame to frame with an AAM (or ASM).

    Parameters
    ----------
    model : aam.AAM or aam.ASM
    method : {"poic", "aic", "sic"}
        Update rule of the frame-to-frame fit. Project-out is the default:
        from a start a few pixels off it is as accurate as "aic" here and
        about twice as fast (see ``benchmarks/bench_tracking.py``). An ASM
        ignores it.
    detector : callable, optional
        ``frame -> (K, 4)`` boxes ``(x, y, w, h)``, largest / best first.
        Default :func:`aam.detect_faces` with the detector the model's detector-box relation
        was learnt for (:func:`aam.boxes.detector_name`). Used to start and to re-acquire.
    smoothing : None, "one_euro", dict or OneEuroFilter
        Temporal smoothing of the reported points (the fits themselves are
        not smoothed): :class:`LandmarkSmoother`, whose parameters a dict gives.
    criteria : (type, max_iter, eps)
        Termination of the frame-to-frame fit (per level).
    levels : int or sequence of int, optional
        Which of the AAM's levels the frame-to-frame fit uses (default: the
        finest of at most 4,000 frame pixels, alone). Re-acquisition always
        uses them all.
    n_shape, n_appearance : int
        Modes used in the frame-to-frame fit.
    thresholds : dict, optional
        ``{"residual": r, "mahalanobis": m}`` above which a fit is lost
        (optionally ``"residual_typical"`` for the quality score). Default:
        ``model.meta["tracking"]`` when it was calibrated for this tracker's
        settings (:func:`calibrate_tracking`), else defaults from the model.
    motion : float
        Damping of the constant-velocity prediction (0: start each frame
        where the last one ended; 1: full constant velocity).
    reacquire_method : str
        Update rule of the full fit that (re-)acquires a face.
    reacquire_starts : int
        Starts of that fit (see :meth:`aam.AAM.fit`).
    redetect_every : int
        While lost, run the detector on every k-th frame (1: every frame).
    box_kind : {"detector", "landmarks"}
        How detector boxes relate to the landmarks; "detector" falls back to
        "landmarks" when the model has no detector relation.
    fps : float
        Frame rate, for the smoothing filter.
    max_candidates : int
        Detector boxes tried per re-acquisition.

    See the example of :mod:`aam.tracking.tracker`.
    """

    def __init__(self, model, *, method="poic", detector=None, smoothing=None, criteria=DEFAULT_TRACK_CRITERIA,
                 levels=None, n_shape=15, n_appearance=10, thresholds=None, motion=1.0,
                 reacquire_method="aic", reacquire_starts=45, redetect_every=1, box_kind="detector",
                 fps=25.0, max_candidates=3):
        if not isinstance(model, LandmarkModel) or getattr(model, "kind", None) not in MODEL_KINDS:
            raise ParameterTypeError(f"model: expected an aam.AAM or aam.ASM, got {type(model).__name__}")
        parse_criteria(criteria)
        self.model = model
        self.is_aam = model.kind == "AAM"
        self.criteria = tuple(criteria)
        fps = as_positive(fps, "fps")
        self.n_shape = None if n_shape is None else as_count(n_shape, "n_shape")
        self.n_appearance = None if n_appearance is None else as_count(n_appearance, "n_appearance")
        if self.is_aam:
            self.method, self.reacquire_method = method, reacquire_method
            self.levels = fitter_settings(model, method, levels=default_track_levels(model) if levels is None
                                          else levels).levels
            self.track_fitter = model.fitter(method=method, levels=self.levels, n_shape=self.n_shape,
                                             n_appearance=self.n_appearance)
            self.full_fitter = model.fitter(method=reacquire_method)
        else:
            self.method = self.reacquire_method = "asm"
            self.levels = None
            self.track_fitter = self.full_fitter = model.fitter()
        if detector is None:
            name = detector_name(getattr(model, "meta", {}) or {}) or DEFAULT_DETECTOR
            detector = functools.partial(detect_faces, detector=name)
        if not callable(detector):
            raise ParameterTypeError(f"detector: expected a callable frame -> boxes, got {type(detector).__name__}")
        self.detector = detector
        self.smoother = make_smoother(smoothing, fps)
        self.motion = as_number(motion, "motion", 0.0, 1.5)
        self.reacquire_starts = as_count(reacquire_starts, "reacquire_starts", 1, MAX_STARTS, "aam.limits.MAX_STARTS")
        self.redetect_every = as_count(redetect_every, "redetect_every", minimum=1)
        box_kind = as_choice(box_kind, ("detector", "landmarks"), "box_kind")
        relations = getattr(model, "meta", {}).get("box_init", {}) or {}
        self.box_kind = box_kind if relations.get(box_kind) is not None else "landmarks"
        self.max_candidates = as_count(max_candidates, "max_candidates", minimum=1)
        self.thresholds = self._thresholds(thresholds)
        self.reset()

    # -- configuration ----------------------------------------------------
    def config(self) -> dict:
        """The settings that the plausibility thresholds depend on (as stored by calibration)."""
        n_shape = self.n_shape if self.is_aam else None
        n_app = self.n_appearance if self.is_aam else None
        return _config_key(self.levels, self.method, n_shape, n_app, self.criteria)

    def _thresholds(self, given):
        if given is not None:
            if not isinstance(given, dict) or "residual" not in given or "mahalanobis" not in given:
                raise ParameterError("thresholds: expected a dict with 'residual' and 'mahalanobis'")
            out = {key: as_number(given[key], f"thresholds: {key}", 0.0, infinite=True)
                   for key in ("residual", "mahalanobis")}
            typical = given.get("residual_typical", 0.5 * out["residual"])
            out["residual_typical"] = as_number(typical, "thresholds: residual_typical", 0.0, infinite=True)
            out["source"] = "given"
            return out
        stored = getattr(self.model, "meta", {}).get("tracking")
        if isinstance(stored, dict):
            for i, entry in enumerate(stored.get("calibrations", [])):
                if isinstance(entry, dict) and entry.get("config") == self.config():
                    entry = check_calibration(entry, f"model.meta['tracking'] calibration {i}")
                    return {"residual": float(entry["residual"]), "mahalanobis": float(entry["mahalanobis"]),
                            "residual_typical": float(entry["residual_typical"]), "source": "calibrated"}
        return _default_thresholds(self.model, self.track_fitter)

    # -- state ------------------------------------------------------------
    def reset(self) -> None:
        """Forget the face: the next frame starts from the detector."""
        self.frame_index = 0
        self._history = []           # raw fitted shapes of the last consecutive tracked frames
        self._gap = 1
        self._lost = False
        self._pending = None
        self._since_detect = None
        if self.smoother is not None:
            self.smoother.reset()

    def start(self, frame: np.ndarray | None = None, *, box=None, shape=None,
              box_kind: str = "landmarks") -> TrackResult | None:
        """Start (again) a track from a box, a shape or the detector.

        Parameters
        ----------
        frame : ndarray, optional
            When given, it is processed at once as the first frame and its
            :class:`TrackResult` returned; otherwise the start applies to the
            next :meth:`update`.
        box : (x, y, w, h), optional
            Face box (a landmark bounding box unless `box_kind` says
            "detector"); a full multi-start fit runs from it.
        shape : (N, 2) array_like, optional
            Landmarks to start from (a fit refines them).
        box_kind : {"landmarks", "detector"}

        Returns
        -------
        TrackResult or None
        """
        self.reset()
        if box is not None and shape is not None:
            raise ParameterError("start: give a box or a shape, not both")
        if shape is not None:
            self._pending = ("shape", as_points(shape, n_points=self.model.n_points, name="shape"))
        elif box is not None:
            self._pending = ("box", self.model.shape_from_box(box, kind=box_kind))
        if frame is not None:
            return self.update(frame)
        return None

    # -- fitting ----------------------------------------------------------
    def fit_frame(self, image: np.ndarray, start: np.ndarray):
        """The frame-to-frame fit from `start`: one start, no regression, the tracker's levels and criteria."""
        return self.track_fitter.fit(image, initial_shape=start, criteria=self.criteria, n_starts=1, regress=False,
                                     keep_history=False)

    def _fit_or_none(self, image, start):
        """:meth:`fit_frame`, or None when the start lies off the image (there is nothing to track there)."""
        try:
            return self.fit_frame(image, start)
        except FitError:
            return None

    def _fit_full(self, image, start, n_starts):
        """The full fit from `start`, or None when it lies off the image."""
        try:
            if self.is_aam:
                return self.full_fitter.fit(image, initial_shape=start, n_starts=n_starts, keep_history=False)
            return self.full_fitter.fit(image, initial_shape=start, keep_history=False)
        except FitError:
            return None

    def plausible(self, result, image_shape: tuple) -> bool:
        """Whether a fit looks like a face: residual and Mahalanobis within the thresholds,
        not diverged, finite, of a sensible size and mostly inside the image."""
        if result is None or result.status == "diverged":
            return False
        pts = result.points
        if not np.isfinite(pts).all():
            return False
        if not (result.residual <= self.thresholds["residual"]
                and result.mahalanobis <= self.thresholds["mahalanobis"]):
            return False
        h, w = image_shape[:2]
        size = 0.5 * float(np.sum(pts.max(axis=0) - pts.min(axis=0)))     # the face size, as evaluation has it
        if size < 8 or size > 4 * max(h, w):
            return False
        inside = np.mean((pts[:, 0] >= -1) & (pts[:, 0] <= w) & (pts[:, 1] >= -1) & (pts[:, 1] <= h))
        return bool(inside >= 0.5)

    def quality(self, result) -> float:
        """0..1 score of a fit's residual: 1 at the typical residual, 0.5 at the loss threshold."""
        if result is None or not np.isfinite(result.residual):
            return float("nan")
        thr, typ = self.thresholds["residual"], self.thresholds["residual_typical"]
        if not np.isfinite(thr):
            return float(np.clip(1.0 - 0.5 * result.mahalanobis / self.thresholds["mahalanobis"], 0.0, 1.0))
        span = max(thr - typ, 1e-9)
        return float(np.clip(1.0 - 0.5 * (result.residual - typ) / span, 0.0, 1.0))

    def _acquire(self, frame, starts):
        """Full fits from the candidate starts, each verified by a tracking fit; the best plausible one."""
        best = None
        for start in starts[: self.max_candidates]:
            full = self._fit_full(frame, start, self.reacquire_starts)
            if full is None or full.status == "diverged":
                continue
            check = self._fit_or_none(frame, full.points)
            if self.plausible(check, frame.shape[:2]) and (best is None or check.residual < best.residual):
                best = check
        return best

    def _detect_starts(self, frame):
        found = self.detector(frame)
        try:
            boxes = np.asarray(found, dtype=np.float64)
        except (TypeError, ValueError):
            boxes = np.zeros((1, 0))
        if boxes.ndim == 0 or (boxes.size or boxes.ndim > 1) and (boxes.ndim > 2 or boxes.shape[-1] != 4):
            raise ParameterError(f"detector: expected (K, 4) boxes (x, y, w, h), got {found!r:.80}")
        boxes = boxes.reshape(-1, 4)
        starts = []
        for box in boxes:
            if box[2] > 0 and box[3] > 0 and np.isfinite(box).all():
                starts.append(self.model.shape_from_box(box, kind=self.box_kind))
        return starts

    # -- the step -----------------------------------------------------------
    def update(self, frame: np.ndarray | None) -> TrackResult:
        """Track into the next frame.

        Parameters
        ----------
        frame : ndarray or None
            BGR or gray as OpenCV gives it; None for a frame that could not
            be decoded (reported as ``"missing"``; the track goes on).

        Returns
        -------
        TrackResult
        """
        t0 = time.perf_counter()
        index = self.frame_index
        self.frame_index += 1
        if frame is None:
            self._gap += 1
            return TrackResult(index, "missing", time_ms=1e3 * (time.perf_counter() - t0))
        check_image(frame, name="frame")    # each fit converts only the part of the frame it reads
        fit_ms = 0.0
        result, state, last = None, "lost", None
        pending, self._pending = self._pending, None

        if pending is not None:
            kind, start = pending
            tf = time.perf_counter()
            if kind == "box":
                result = self._acquire(frame, [start])
            else:
                r = self._fit_or_none(frame, start)
                result = r if self.plausible(r, frame.shape[:2]) else self._acquire(frame, [start])
            fit_ms += 1e3 * (time.perf_counter() - tf)
            state = "reacquired" if result is not None else "lost"
        elif self._history and not self._lost:
            prev = self._history[-1]
            if len(self._history) >= 2 and self._gap == 1 and self.motion > 0:
                start = predict_shape(prev, self._history[-2], self.motion)
            else:
                start = prev
            tf = time.perf_counter()
            r = self._fit_or_none(frame, start)
            fit_ms += 1e3 * (time.perf_counter() - tf)
            if self.plausible(r, frame.shape[:2]):
                result, state = r, "tracking"
            else:
                # lost: try to find the face again on this very frame
                self._history = []
                tf = time.perf_counter()
                result = self._reacquire(frame, force=True)
                fit_ms += 1e3 * (time.perf_counter() - tf)
                state = "reacquired" if result is not None else "lost"
                last = r
        else:
            tf = time.perf_counter()
            result = self._reacquire(frame, force=False)
            fit_ms += 1e3 * (time.perf_counter() - tf)
            state = "reacquired" if result is not None else "lost"

        if result is None:
            self._lost = True
            self._history = []
            if self.smoother is not None:
                self.smoother.reset()
            return TrackResult(index, "lost", quality=self.quality(last),
                               residual=getattr(last, "residual", float("nan")),
                               mahalanobis=getattr(last, "mahalanobis", float("nan")),
                               time_ms=1e3 * (time.perf_counter() - t0), fit_ms=fit_ms)
        if state == "reacquired" and self.smoother is not None:
            self.smoother.reset()
        self._lost = False
        raw = np.array(result.points, dtype=np.float64)
        self._history = (self._history + [raw])[-2:] if state == "tracking" else [raw]
        gap, self._gap = self._gap, 1
        points = self.smoother(raw, gap=gap) if self.smoother is not None else raw.copy()
        return TrackResult(index, state, points=points, quality=self.quality(result), residual=result.residual,
                           mahalanobis=result.mahalanobis, time_ms=1e3 * (time.perf_counter() - t0),
                           fit_ms=fit_ms, raw_points=raw)

    def _reacquire(self, frame, force):
        if not force and self._since_detect is not None and self._since_detect + 1 < self.redetect_every:
            self._since_detect += 1
            return None
        self._since_detect = 0
        starts = self._detect_starts(frame)
        if not starts:
            return None
        return self._acquire(frame, starts)
