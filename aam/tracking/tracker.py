"""The tracker: fit each frame from the last one, say when the face is lost, find it again.

A :class:`Tracker` starts from a face detector's box (or a given box or
shape) with a full multi-start fit, then fits each next frame from the
previous landmarks moved by the face's recent motion (a constant-velocity
prediction of its similarity pose, :mod:`.motion`), with one start, one
resolution level and a couple of iterations -- a fraction of the cost of a
fit from a box.

Every fit is judged by its plausibility: the RMS texture residual
(``FitResult.residual``, large where the image is unlike a face) and the
shape's Mahalanobis distance are compared with thresholds that
:func:`~aam.tracking.calibrate_tracking` measures on training images
(stored in ``model.meta["tracking"]`` and saved with the model) or, without
them, derived from the model's own texture statistics; the two give the
frame's quality score (1 for a typical good fit, 0.5 at the loss threshold).

A frame is *doubtful* when its quality is below the calibrated doubt level
(``thresholds["quality_doubt"]``, where few good fits and most wrong ones
fall on training images), when its residual or Mahalanobis distance lies
far above this track's own baseline (:data:`USUAL_DEVIATIONS` of its typical
deviations: a fit sliding off a face the model knows well), or when the
face moved far from the motion prediction. Only then does the tracker spend more (``recover=True``): a
fit from the last good frame, the full fitter (all levels) from the best
candidate so far, a wider search (its multi-start search with the learnt
start regression at the coarse level) and, if the quality is still below
the doubt level, a fresh detection with full fits -- stopping at the first
good candidate, else keeping the one of best quality. A good frame costs one frame-to-frame fit, as before.

The state says what the tracker knows: ``"tracking"`` for a good fit,
``"uncertain"`` (points given, not to be trusted) for a plausible fit below
the doubt level, ``"lost"`` (no points) for none; after `max_uncertain`
uncertain frames in a row the face is declared lost and looked for with
the detector, so a doubtful segment ends within a few frames. A lost face
is re-acquired with the detector and a full fit, which must itself pass the
plausibility test before the tracker reports ``"reacquired"``.

Each result also carries a per-point confidence (:mod:`.confidence`: the
local appearance residual around each landmark), computed when first read.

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
import math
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
from ..validation import as_bool, as_choice, as_count, as_number, as_points, as_positive, check_image
from .confidence import PointConfidence
from .motion import predict_shape
from .smoothing import make_smoother

__all__ = ["Tracker", "TrackResult", "STATES", "DEFAULT_TRACK_CRITERIA", "TRACKING_FRAME_PIXELS",
           "default_track_levels", "quality_score", "DEFAULT_QUALITY_DOUBT"]

#: The states of :class:`TrackResult` (``"missing"``: the frame could not be decoded).
STATES = ("tracking", "uncertain", "lost", "reacquired", "missing")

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
        ``"tracking"`` (a good fit from the previous frame), ``"uncertain"``
        (a plausible fit whose quality is below the doubt level even after
        the recovery: points given, not to be trusted), ``"reacquired"``
        (found again by the detector after a loss, or at the start),
        ``"lost"`` (no plausible face: `points` is None) or ``"missing"``
        (the frame could not be decoded).
    points : (N, 2) ndarray or None
        Landmarks (smoothed when the tracker smooths), 0-based pixels.
    quality : float
        Plausibility score in (0, 1) (:meth:`Tracker.quality`): about 0.98
        at the calibrated typical residual and Mahalanobis distance, 0.5 at
        the loss threshold, near 0 well beyond it; NaN when nothing was fitted.
    residual, mahalanobis : float
        Of the last fit on this frame (NaN when none).
    time_ms : float
        Time spent in :meth:`Tracker.update` on this frame.
    fit_ms : float
        Of which in model fits and detection.
    raw_points : (N, 2) ndarray or None
        The fit before smoothing.
    recovered : str
        What gave the points: ``""`` (the frame-to-frame fit), ``"previous"``
        (a fit from the last good frame), ``"refine"`` (the full fitter from
        the best so far), ``"search"`` (the wider search) or ``"detection"``
        (a fresh detection).
    confidence : (N,) ndarray or None
        Per-point confidence in [0, 1] of the raw points (:mod:`.confidence`;
        computed when first read; None without points or for an ASM).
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
    recovered: str = ""
    _confidence: object = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """True when the frame has landmarks."""
        return self.points is not None

    @property
    def confidence(self):
        """Per-point confidence (N,) in [0, 1], or None (see the class)."""
        if callable(self._confidence):
            self._confidence = self._confidence()
        return self._confidence


#: The frame-to-frame fit of an AAM uses, by default, its finest level of at
#: most this many frame pixels (the finest of the default models, the middle
#: one of 10,000-pixel three-level models): on synthetic faces and LFPW it
#: tracks as accurately as a 10,000-pixel frame at a quarter of the work.
TRACKING_FRAME_PIXELS = 4000


def default_track_levels(model) -> tuple:
    """The levels of an AAM the frame-to-frame fit uses by default (see :data:`TRACKING_FRAME_PIXELS`)."""
    small = [i for i, lv in enumerate(model.levels) if lv.warp.n_pixels <= TRACKING_FRAME_PIXELS]
    return (small[-1] if small else 0,)


def _config_key(levels, method, n_shape, n_appearance, criteria, prior_weight=None):
    key = {"levels": None if levels is None else list(levels), "method": method,
           "n_shape": None if n_shape is None else int(n_shape),
           "n_appearance": None if n_appearance is None else int(n_appearance),
           "max_iter": int(criteria[1])}
    if prior_weight is not None:                # an AAM's: its fits' residuals and distances depend on it
        key["prior_weight"] = float(prior_weight)
    return key


def stored_config(stored, current: dict):
    """A stored calibration's ``config`` as `current` (a :meth:`Tracker.config`) would read: an AAM's
    calibrated before fits had a prior weight was calibrated with weight 1."""
    if isinstance(stored, dict) and "prior_weight" in current and "prior_weight" not in stored:
        return {**stored, "prior_weight": 1.0}
    return stored


#: Good frames a track's typical residual and Mahalanobis distance average over (see :meth:`Tracker.quality`).
BASELINE_FRAMES = 50

#: A fit whose residual or Mahalanobis distance lies more than this many of the track's typical
#: absolute deviations above its baseline is doubtful (the fit may be drifting off this person's face).
USUAL_DEVIATIONS = 6.0

#: The quality below which a frame is doubtful when no calibration says otherwise.
DEFAULT_QUALITY_DOUBT = 0.7

#: The optional calibrated levels a calibration entry may hold besides :data:`~aam.fitting.protocol.CALIBRATION_KEYS`.
OPTIONAL_LEVELS = ("quality_doubt", "mahalanobis_typical")


def _default_thresholds(model, fitter):
    """Thresholds from the model alone, when no calibration is stored.

    Residual: 60 % of the way from a good fit's typical residual to that of
    a texture unrelated to the model (:meth:`aam.fitting.Fitter.residual_range`;
    infinite for an ASM, whose residual has no such scale). Mahalanobis: 1.5
    times the 99.9 % chi bound, typically 0.6 times that (fits of real
    frames lie well beyond the chi distribution's median). Doubt:
    :data:`DEFAULT_QUALITY_DOUBT`.
    """
    n = int(model.shape_model.n_modes)
    maha = 1.5 * chi_bound(0.999, n)
    good, bad = fitter.residual_range()
    threshold = good + 0.6 * (bad - good) if np.isfinite(bad) else float("inf")
    return {"residual": threshold, "residual_typical": good, "mahalanobis": maha,
            "mahalanobis_typical": 0.6 * maha, "quality_doubt": DEFAULT_QUALITY_DOUBT,
            "source": "default"}


def quality_score(residual: float, mahalanobis: float, thresholds: dict, typical=None) -> float:
    """A fit's plausibility as a score in (0, 1): ``1 / (1 + exp(4 (x - 1)))``.

    ``x`` is the larger of the residual's and the Mahalanobis distance's
    position between their typical value (0) and their loss threshold (1)
    in `thresholds` (``residual``, ``residual_typical``, ``mahalanobis``,
    ``mahalanobis_typical``; an infinite residual threshold leaves the
    Mahalanobis distance alone), so the score is about 0.98 for a typical fit
    and 0.5 at the threshold, and keeps ranking fits on both sides (it does
    not saturate). `typical`, ``(residual, mahalanobis)``, replaces the
    typical values (a track's own, see :class:`Tracker`). NaN for a NaN residual.

    Examples
    --------
    >>> t = {"residual": 1.0, "residual_typical": 0.5, "mahalanobis": 10.0, "mahalanobis_typical": 4.0}
    >>> round(quality_score(0.5, 4.0, t), 3), quality_score(1.0, 4.0, t), quality_score(0.5, 10.0, t)
    (0.982, 0.5, 0.5)
    """
    if not np.isfinite(residual):
        return float("nan")
    t = thresholds
    r_typ, m_typ = (t["residual_typical"], t["mahalanobis_typical"]) if typical is None else typical
    x = (mahalanobis - m_typ) / max(t["mahalanobis"] - m_typ, 1e-9)
    if t["residual"] < math.inf:
        x = max(x, (residual - r_typ) / max(t["residual"] - r_typ, 1e-9))
    return 1.0 / (1.0 + math.exp(min(4.0 * (x - 1.0), 50.0)))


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
    recover : bool
        Spend more on doubtful frames (a fit from the last good frame, a wider
        search, a fresh detection) and keep the best; False: report them as
        they are (``"uncertain"``).
    recover_starts : int
        Starts of the wider search's coarse level (with the start regression).
    max_uncertain : int
        After this many ``"uncertain"`` frames in a row the face is declared
        lost (and looked for again by the detector).
    max_motion : float
        A fit that ended more than this many face sizes away from the motion
        prediction (or changed its size by more than this fraction) is doubtful.

    See the example of :mod:`aam.tracking.tracker`.
    """

    def __init__(self, model, *, method="poic", detector=None, smoothing=None, criteria=DEFAULT_TRACK_CRITERIA,
                 levels=None, n_shape=15, n_appearance=10, thresholds=None, motion=1.0,
                 reacquire_method="aic", reacquire_starts=45, redetect_every=1, box_kind="detector",
                 fps=25.0, max_candidates=3, recover=True, recover_starts=9, max_uncertain=3, max_motion=0.25):
        if not isinstance(model, LandmarkModel) or getattr(model, "kind", None) not in MODEL_KINDS:
            raise ParameterTypeError(f"model: expected an aam.AAM or aam.ASM, got {type(model).__name__}")
        parse_criteria(criteria)
        self.model = model
        self._point_levels = (None, None)
        self._scorer = None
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
        self.recover = as_bool(recover, "recover")
        self.recover_starts = as_count(recover_starts, "recover_starts", 1, MAX_STARTS, "aam.limits.MAX_STARTS")
        self.max_uncertain = as_count(max_uncertain, "max_uncertain", minimum=1)
        self.max_motion = as_number(max_motion, "max_motion", 0.0, open_minimum=True)
        self.thresholds = self._thresholds(thresholds)
        self.reset()

    # -- configuration ----------------------------------------------------
    def config(self) -> dict:
        """The settings that the plausibility thresholds depend on (as stored by calibration)."""
        n_shape = self.n_shape if self.is_aam else None
        n_app = self.n_appearance if self.is_aam else None
        weight = self.track_fitter.settings.prior_weight if self.is_aam else None
        return _config_key(self.levels, self.method, n_shape, n_app, self.criteria, weight)

    def _thresholds(self, given):
        self._scorer, self._point_levels = None, (None, None)     # the per-point levels follow the thresholds
        if given is not None:
            if not isinstance(given, dict) or "residual" not in given or "mahalanobis" not in given:
                raise ParameterError("thresholds: expected a dict with 'residual' and 'mahalanobis'")
            out = {key: as_number(given[key], f"thresholds: {key}", 0.0, infinite=True)
                   for key in ("residual", "mahalanobis")}
            typical = given.get("residual_typical", 0.5 * out["residual"])
            out["residual_typical"] = as_number(typical, "thresholds: residual_typical", 0.0, infinite=True)
            out["mahalanobis_typical"] = as_number(given.get("mahalanobis_typical", 0.6 * out["mahalanobis"]),
                                                   "thresholds: mahalanobis_typical", 0.0, infinite=True)
            out["quality_doubt"] = as_number(given.get("quality_doubt", DEFAULT_QUALITY_DOUBT),
                                             "thresholds: quality_doubt", 0.0, 1.0)
            out["source"] = "given"
            return out
        defaults = _default_thresholds(self.model, self.track_fitter)
        stored = getattr(self.model, "meta", {}).get("tracking")
        if isinstance(stored, dict):
            for i, entry in enumerate(stored.get("calibrations", [])):
                if isinstance(entry, dict) and stored_config(entry.get("config"), self.config()) == self.config():
                    name = f"model.meta['tracking'] calibration {i}"
                    entry = check_calibration(entry, name)
                    out = {key: float(entry[key]) for key in ("residual", "mahalanobis", "residual_typical")}
                    for key in OPTIONAL_LEVELS:
                        out[key] = (as_number(entry[key], f"{name}: {key}", 0.0, 1.0 if key == "quality_doubt"
                                              else None) if key in entry else defaults[key])
                    out["source"] = "calibrated"
                    self._point_levels = entry.get("point_typical"), entry.get("point_unrelated")
                    return out
        return defaults

    # -- state ------------------------------------------------------------
    def reset(self) -> None:
        """Forget the face: the next frame starts from the detector."""
        self.frame_index = 0
        self._history = []           # raw fitted shapes of the last consecutive tracked frames
        self._gap = 1
        self._lost = False
        self._pending = None
        self._since_detect = None
        self._good = None            # raw points of the last good frame
        self._uncertain = 0          # "uncertain" frames in a row
        self._baseline = None        # the track's typical (residual, mahalanobis)
        self._spread = None          # and their typical absolute deviations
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

    def _fit_full(self, image, start, n_starts, regress=None):
        """The full fit from `start` (`regress`: None for the fitter's default), or None when it lies off
        the image."""
        try:
            if self.is_aam:
                return self.full_fitter.fit(image, initial_shape=start, n_starts=n_starts, keep_history=False,
                                            regress=regress)
            return self.full_fitter.fit(image, initial_shape=start, keep_history=False)
        except FitError:
            return None

    def plausible(self, result, image_shape: tuple) -> bool:
        """Whether a fit looks like a face: residual and Mahalanobis within the thresholds,
        not diverged, finite, of a sensible size and mostly inside the image."""
        return self._box_check(result, image_shape) is not None

    def _box_check(self, result, image_shape):
        """The points' bounding box ``(low, high)`` when the fit is plausible (:meth:`plausible`), else None
        (the box serves the motion test of :meth:`good`: a few reductions a frame, no more)."""
        if result is None or result.status == "diverged":
            return None
        if not (result.residual <= self.thresholds["residual"]
                and result.mahalanobis <= self.thresholds["mahalanobis"]):
            return None
        pts = result.points
        low, high = pts.min(axis=0), pts.max(axis=0)
        if not (np.isfinite(low).all() and np.isfinite(high).all()):
            return None
        h, w = image_shape[:2]
        size = 0.5 * float(high[0] - low[0] + high[1] - low[1])     # the face size, as evaluation has it
        if size < 8 or size > 4 * max(h, w):
            return None
        if low[0] >= -1 and low[1] >= -1 and high[0] <= w and high[1] <= h:
            return low, high
        inside = np.mean((pts[:, 0] >= -1) & (pts[:, 0] <= w) & (pts[:, 1] >= -1) & (pts[:, 1] <= h))
        return (low, high) if inside >= 0.5 else None

    def quality(self, result) -> float:
        """Score in (0, 1) of a fit's plausibility (:func:`quality_score` with the tracker's thresholds
        and the track's typical residual and Mahalanobis distance); NaN for no fit.

        The track's typical values follow its good frames (an exponential average over about
        :data:`BASELINE_FRAMES` of them), never above the calibrated ones: a person the model fits
        better than its calibration faces has a lower baseline, and a fit drifting off that person's
        face is doubtful sooner.
        """
        if result is None:
            return float("nan")
        return quality_score(result.residual, result.mahalanobis, self.thresholds, self._baseline)

    def good(self, result, quality: float, image_shape: tuple, start=None, usual: bool = False) -> bool:
        """Whether a fit needs nothing more: plausible, quality at least the doubt level; with `usual`,
        residual and Mahalanobis distance within :data:`USUAL_DEVIATIONS` of the track's typical
        deviations from its baseline; and, given the `start` it was fitted from, not far from it: its
        box's centre moved at most `max_motion` face sizes and its size changed by at most that fraction."""
        if not quality >= self.thresholds["quality_doubt"]:
            return False
        if usual and self._spread is not None:
            (r0, m0), (dr, dm) = self._baseline, self._spread
            if result.residual > r0 + USUAL_DEVIATIONS * dr or result.mahalanobis > m0 + USUAL_DEVIATIONS * dm:
                return False
        box = self._box_check(result, image_shape)
        if box is None:
            return False
        if start is None:
            return True
        low, high = box
        s_low, s_high = start.min(axis=0), start.max(axis=0)
        size = max(0.5 * float(s_high[0] - s_low[0] + s_high[1] - s_low[1]), 1e-9)
        dx = 0.5 * float(low[0] + high[0] - s_low[0] - s_high[0])
        dy = 0.5 * float(low[1] + high[1] - s_low[1] - s_high[1])
        grown = 0.5 * float(high[0] - low[0] + high[1] - low[1]) / size
        limit = self.max_motion
        return math.hypot(dx, dy) <= limit * size and 1.0 / (1.0 + limit) <= grown <= 1.0 + limit

    def point_confidence(self, image: np.ndarray, points: np.ndarray):
        """Per-point confidence (N,) of `points` on `image` (:class:`~aam.tracking.confidence.PointConfidence`
        at the tracker's level, with the calibrated per-point levels when stored); None for an ASM or
        points off the image."""
        if not self.is_aam:
            return None
        if self._scorer is None:
            typical, unrelated = self._point_levels
            self._scorer = PointConfidence(self.track_fitter, typical, unrelated)
        try:
            return self._scorer(image, points)
        except FitError:
            return None

    def _acquire(self, frame, starts, n_starts=None, regress=None):
        """Full fits from the candidate starts, each verified by a tracking fit; the plausible one of
        best quality (None if none is)."""
        best, best_q = None, -1.0
        for start in starts[: self.max_candidates]:
            full = self._fit_full(frame, start, self.reacquire_starts if n_starts is None else n_starts, regress)
            if full is None or full.status == "diverged":
                continue
            check = self._fit_or_none(frame, full.points)
            q = self.quality(check)
            if self.plausible(check, frame.shape[:2]) and q > best_q:
                best, best_q = check, q
        return best

    def _recover(self, frame, first, start, severe=True):
        """Spend more on a doubtful frame: a fit from the last good frame, then the full fitter from the
        best so far, then a wider search from there, then (when `severe`: the first fit is below the doubt level, not merely unusual for
        the track or far from the prediction) a fresh detection; stop at the first good and usual
        candidate. Returns ``(result or None, how)`` of the plausible candidate of best quality."""
        shape = frame.shape[:2]
        cands = [(first, "")] if self.plausible(first, shape) else []

        def done(r):
            return r is not None and self.good(r, self.quality(r), shape, usual=True)

        if self._good is not None:
            r = self._fit_or_none(frame, self._good)
            if self.plausible(r, shape):
                cands.append((r, "previous"))
                if done(r):
                    return r, "previous"
        if cands:
            base = max(cands, key=lambda c: self.quality(c[0]))[0].points
        else:
            base = self._good if self._good is not None else start
        if self.is_aam:          # the full fitter (all levels, its own update rule) from the best so far
            r = self._acquire(frame, [base], 1, regress=False)
            if r is not None:
                cands.append((r, "refine"))
                if done(r):
                    return r, "refine"
        r = self._acquire(frame, [base], self.recover_starts)
        if r is not None:
            cands.append((r, "search"))
            if done(r):
                return r, "search"
        starts = self._detect_starts(frame) if severe else []
        if starts:
            r = self._acquire(frame, starts)
            if r is not None:
                cands.append((r, "detection"))
        if not cands:
            return None, ""
        return max(cands, key=lambda c: self.quality(c[0]))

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
        shape = frame.shape[:2]
        result, state, last, how, verdict = None, "lost", None, "", None
        pending, self._pending = self._pending, None
        tf = time.perf_counter()

        if pending is not None:
            kind, start = pending
            if kind == "box":
                result = self._acquire(frame, [start])
            else:
                r = self._fit_or_none(frame, start)
                result = r if self.plausible(r, shape) else self._acquire(frame, [start])
            state = "reacquired"
        elif self._history and not self._lost:
            prev = self._history[-1]
            if len(self._history) >= 2 and self._gap == 1 and self.motion > 0:
                start = predict_shape(prev, self._history[-2], self.motion)
            else:
                start = prev
            r = self._fit_or_none(frame, start)
            quality = self.quality(r)
            if r is not None and self.good(r, quality, shape, start, usual=True):
                result, state, verdict = r, "tracking", True      # the fast path: one frame-to-frame fit
            elif self.recover:
                severe = not (r is not None and self.good(r, quality, shape))
                result, how = self._recover(frame, r, start, severe)
                state, last = "tracking", r
            elif self.plausible(r, shape):
                result, state = r, "tracking"
            else:
                # lost: try to find the face again on this very frame
                self._history = []
                result = self._reacquire(frame, force=True)
                state, last = "reacquired", r
        else:
            result = self._reacquire(frame, force=False)
            state = "reacquired"
        fit_ms = 1e3 * (time.perf_counter() - tf)

        if verdict is None:
            quality = self.quality(result)
        if verdict is None and result is not None:
            verdict = self.good(result, quality, shape)
        if result is not None and not verdict:
            state = "uncertain"
            self._uncertain += 1
            if self._uncertain > self.max_uncertain:         # a doubtful segment ends here: look afresh
                result, last = None, result
        else:
            self._uncertain = 0
        if result is None:
            self._lost = True
            self._history = []
            self._uncertain = 0
            if self.smoother is not None:
                self.smoother.reset()
            return TrackResult(index, "lost", quality=self.quality(last),
                               residual=getattr(last, "residual", float("nan")),
                               mahalanobis=getattr(last, "mahalanobis", float("nan")),
                               time_ms=1e3 * (time.perf_counter() - t0), fit_ms=fit_ms)
        if (state == "reacquired" or how) and self.smoother is not None:
            self.smoother.reset()
        self._lost = False
        raw = np.array(result.points, dtype=np.float64)
        if state == "tracking" and not how:
            self._history = (self._history + [raw])[-2:]
        else:
            self._history = [raw]
        if state != "uncertain":
            self._good = raw
            if verdict is True or how:            # a usual frame (or a recovered one): the track's baseline
                self._update_baseline(result)
        gap, self._gap = self._gap, 1
        points = self.smoother(raw, gap=gap) if self.smoother is not None else raw.copy()
        confidence = functools.partial(self.point_confidence, frame, raw) if self.is_aam else None
        return TrackResult(index, state, points=points, quality=quality, residual=result.residual,
                           mahalanobis=result.mahalanobis, time_ms=1e3 * (time.perf_counter() - t0),
                           fit_ms=fit_ms, raw_points=raw, recovered=how, _confidence=confidence)

    def _update_baseline(self, result):
        """Follow the track's typical residual and Mahalanobis distance on a good frame."""
        t = self.thresholds
        r, m = min(result.residual, t["residual_typical"]), min(result.mahalanobis, t["mahalanobis_typical"])
        if self._baseline is None:
            self._baseline = (r, m)
            self._spread = (0.1 * (t["residual"] - t["residual_typical"]),
                            0.1 * (t["mahalanobis"] - t["mahalanobis_typical"]))
        else:
            a = 1.0 / BASELINE_FRAMES
            (r0, m0), (dr, dm) = self._baseline, self._spread
            self._baseline = (r0 + a * (r - r0), m0 + a * (m - m0))
            self._spread = (dr + a * (abs(result.residual - r0) - dr), dm + a * (abs(result.mahalanobis - m0) - dm))

    def _reacquire(self, frame, force):
        if not force and self._since_detect is not None and self._since_detect + 1 < self.redetect_every:
            self._since_detect += 1
            return None
        self._since_detect = 0
        starts = self._detect_starts(frame)
        if not starts:
            return None
        return self._acquire(frame, starts)
