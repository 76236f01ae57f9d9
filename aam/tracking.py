"""Tracking landmarks through a video: fit each frame from the last one.

A :class:`Tracker` starts from a face detector's box (or a given box or
shape) with a full multi-start fit, then fits each next frame from the
previous landmarks moved by the face's recent motion (a constant-velocity
prediction of its similarity pose), with one start, one resolution level and
a couple of iterations -- a fraction of the cost of a fit from a box.

Loss is detected from the plausibility of each fit: the RMS texture
residual (``FitResult.residual``, large where the image is unlike a face)
and the shape's Mahalanobis distance are compared with thresholds that
:func:`calibrate_tracking` measures on training images (stored in
``model.meta["tracking"]`` and saved with the model) or, without them,
derived from the model's own texture statistics. A lost face is re-acquired
with the detector and a full fit, which must itself pass the plausibility
test before the tracker reports ``"reacquired"``; meanwhile it reports
``"lost"`` and no points rather than fitting garbage.

:func:`open_video` reads a video file, a camera or a folder of images,
reporting undecodable frames as ``None``; :func:`track_video` runs a tracker
over one and writes a CSV, optional ``.pts`` files and an overlay video.

Examples
--------
>>> tracker = Tracker(model)                               # doctest: +SKIP
>>> for frame in open_video("talk.mp4"):                   # doctest: +SKIP
...     result = tracker.update(frame)
...     print(result.frame_index, result.state, result.quality)
"""

import csv
import math
import os
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from .detection import detect_faces
from .errors import ParameterTypeError, VideoError
from .fitting.criteria import parse_criteria
from .fitting.fitter import fitter_settings
from .fitting.protocol import MODEL_KINDS, LandmarkModel
from .shape_model import chi_bound
from .validation import as_count, as_gray, as_points, check_image
from .video import VideoReader, VideoWriter, open_video

__all__ = [
    "TrackResult",
    "Tracker",
    "OneEuroFilter",
    "LandmarkSmoother",
    "VideoError",
    "VideoReader",
    "open_video",
    "track_video",
    "calibrate_tracking",
    "draw_track",
    "STATES",
]

#: The states of :class:`TrackResult` (``"missing"``: the frame could not be decoded).
STATES = ("tracking", "lost", "reacquired", "missing")

#: Frame-to-frame fit: iterations per level and the stop threshold (reference-frame pixels).
DEFAULT_TRACK_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 3, 0.2)


# ---------------------------------------------------------------------------
# results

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
    def ok(self):
        """True when the frame has landmarks."""
        return self.points is not None


# ---------------------------------------------------------------------------
# smoothing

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

    def __init__(self, freq=25.0, min_cutoff=1.0, beta=0.05, d_cutoff=1.0):
        for name, v in (("freq", freq), ("min_cutoff", min_cutoff), ("d_cutoff", d_cutoff)):
            if not (isinstance(v, (int, float, np.integer, np.floating)) and v > 0):
                raise ValueError(f"{name}: expected a positive number, got {v!r}")
        if not (isinstance(beta, (int, float, np.integer, np.floating)) and beta >= 0):
            raise ValueError(f"beta: expected a number >= 0, got {beta!r}")
        self.freq, self.min_cutoff, self.beta, self.d_cutoff = float(freq), float(min_cutoff), float(beta), \
            float(d_cutoff)
        self.reset()

    def reset(self):
        """Forget the past: the next value passes unfiltered."""
        self._x = None
        self._dx = None

    def _alpha(self, cutoff):
        tau = 1.0 / (2.0 * math.pi * cutoff)
        return 1.0 / (1.0 + tau * self.freq)

    def __call__(self, x, gap=1):
        """Filter the next value `x`; `gap` frames since the last one."""
        x = np.asarray(x, dtype=np.float64)
        if self._x is None:
            self._x, self._dx = x.copy(), np.zeros_like(x)
            return x.copy()
        dt_freq = self.freq / max(int(gap), 1)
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
    d_cutoff : float

    Examples
    --------
    >>> s = LandmarkSmoother()
    >>> s(np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])).shape
    (3, 2)
    """

    def __init__(self, freq=25.0, min_cutoff=1.0, beta=0.2, pose_min_cutoff=1.0, pose_beta=1.0, d_cutoff=1.0):
        self.shape_filter = OneEuroFilter(freq, min_cutoff, beta, d_cutoff)
        self.pose_filter = OneEuroFilter(freq, pose_min_cutoff, pose_beta, d_cutoff)
        self.reset()

    def reset(self):
        """Forget the past (after a loss or a jump)."""
        self._ref = None
        self.shape_filter.reset()
        self.pose_filter.reset()

    def __call__(self, points, gap=1):
        """The smoothed version of the next `points`; `gap` frames since the last call."""
        pts = as_points(points, name="points")
        if self._ref is None:
            self._ref = pts - pts.mean(axis=0)
            self._size = max(float(np.sqrt(np.mean(np.sum(self._ref ** 2, axis=1)))), 1e-9)
        a, c_ref, c_img = _similarity_complex(self._ref, pts)
        if abs(a) < 1e-12:
            return pts.copy()
        local = _apply_complex(pts, 1.0 / a, c_img, c_ref)
        local = self.shape_filter(local, gap=gap)
        pose = self.pose_filter(np.array([a.real * self._size, a.imag * self._size, c_img.real, c_img.imag]),
                                gap=gap)
        a_f = complex(pose[0], pose[1]) / self._size
        return _apply_complex(local, a_f, c_ref, complex(pose[2], pose[3]))


def _make_smoother(smoothing, freq):
    if smoothing is None or smoothing is False:
        return None
    if isinstance(smoothing, (OneEuroFilter, LandmarkSmoother)):
        return smoothing
    if isinstance(smoothing, str):
        if smoothing != "one_euro":
            raise ValueError(f"smoothing: unknown {smoothing!r}; use None or 'one_euro'")
        return LandmarkSmoother(freq=freq)
    if isinstance(smoothing, dict):
        opts = dict(smoothing)
        kind = opts.pop("kind", "one_euro")
        if kind != "one_euro":
            raise ValueError(f"smoothing: unknown kind {kind!r}; use 'one_euro'")
        opts.setdefault("freq", freq)
        try:
            return LandmarkSmoother(**opts)
        except TypeError as exc:
            raise ValueError(f"smoothing: {exc}") from None
    raise ValueError(f"smoothing: expected None, 'one_euro', a dict of its parameters or a LandmarkSmoother, "
                     f"got {type(smoothing).__name__}")


# ---------------------------------------------------------------------------
# geometry helpers

def _similarity_complex(src, dst):
    """Least-squares similarity ``dst ~ a * (src - cs) + cd`` with complex `a`; returns (a, cs, cd)."""
    zs = src[:, 0] + 1j * src[:, 1]
    zd = dst[:, 0] + 1j * dst[:, 1]
    cs, cd = zs.mean(), zd.mean()
    u, v = zs - cs, zd - cd
    den = float(np.vdot(u, u).real)
    a = complex(np.vdot(u, v) / den) if den > 1e-12 else 1.0 + 0j
    return a, cs, cd


def _apply_complex(points, a, c_from, c_to):
    z = points[:, 0] + 1j * points[:, 1]
    w = a * (z - c_from) + c_to
    return np.stack([w.real, w.imag], axis=1)


def predict_shape(prev, prev2, damping=1.0):
    """Constant-velocity prediction of the next shape from the last two.

    The similarity (translation, rotation, scale) taking `prev2` to `prev`
    is applied once more to `prev`, scaled by `damping` (0: no motion
    model, 1: full constant velocity). The shape itself is not extrapolated.
    """
    a, c2, c1 = _similarity_complex(prev2, prev)
    if damping != 1.0:
        a = abs(a) ** damping * np.exp(1j * damping * np.angle(a))
    step = damping * (c1 - c2)
    return _apply_complex(prev, a, c1, c1 + step)


def residual_motion(prev, cur):
    """Mean landmark motion from `prev` to `cur` left after the best similarity (pixels)."""
    a, cs, cd = _similarity_complex(prev, cur)
    moved = _apply_complex(prev, a, cs, cd)
    return float(np.mean(np.linalg.norm(cur - moved, axis=1)))


def _face_scale(points):
    lo, hi = points.min(axis=0), points.max(axis=0)
    return float(0.5 * np.sum(hi - lo))


# ---------------------------------------------------------------------------
# the model seen by the tracker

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


# ---------------------------------------------------------------------------
# the tracker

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
        Default :func:`aam.detect_faces`. Used to start and to re-acquire.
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

    Examples
    --------
    >>> tracker = Tracker(model, smoothing="one_euro")   # doctest: +SKIP
    >>> results = [tracker.update(f) for f in frames]    # doctest: +SKIP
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
            detector = detect_faces
        if not callable(detector):
            raise ParameterTypeError(f"detector: expected a callable frame -> boxes, got {type(detector).__name__}")
        self.detector = detector
        self.smoother = _make_smoother(smoothing, fps)
        if not 0.0 <= float(motion) <= 1.5:
            raise ValueError(f"motion: expected a damping in [0, 1.5], got {motion!r}")
        self.motion = float(motion)
        self.reacquire_starts = int(reacquire_starts)
        if int(redetect_every) < 1:
            raise ValueError(f"redetect_every: expected an integer >= 1, got {redetect_every!r}")
        self.redetect_every = int(redetect_every)
        if box_kind not in ("detector", "landmarks"):
            raise ValueError(f"box_kind: expected 'detector' or 'landmarks', got {box_kind!r}")
        relations = getattr(model, "meta", {}).get("box_init", {}) or {}
        self.box_kind = box_kind if relations.get(box_kind) is not None else "landmarks"
        self.max_candidates = max(1, int(max_candidates))
        self.thresholds = self._thresholds(thresholds)
        self.reset()

    # -- configuration ----------------------------------------------------
    def config(self):
        """The settings that the plausibility thresholds depend on (as stored by calibration)."""
        n_shape = self.n_shape if self.is_aam else None
        n_app = self.n_appearance if self.is_aam else None
        return _config_key(self.levels, self.method, n_shape, n_app, self.criteria)

    def _thresholds(self, given):
        if given is not None:
            try:
                out = {"residual": float(given["residual"]), "mahalanobis": float(given["mahalanobis"])}
            except (KeyError, TypeError, ValueError):
                raise ValueError("thresholds: expected a dict with 'residual' and 'mahalanobis'") from None
            out["residual_typical"] = float(given.get("residual_typical", 0.5 * out["residual"]))
            out["source"] = "given"
            return out
        stored = getattr(self.model, "meta", {}).get("tracking")
        if isinstance(stored, dict):
            for entry in stored.get("calibrations", []):
                if entry.get("config") == self.config():
                    return {"residual": float(entry["residual"]), "mahalanobis": float(entry["mahalanobis"]),
                            "residual_typical": float(entry["residual_typical"]), "source": "calibrated"}
        return _default_thresholds(self.model, self.track_fitter)

    # -- state ------------------------------------------------------------
    def reset(self):
        """Forget the face: the next frame starts from the detector."""
        self.frame_index = 0
        self._history = []           # raw fitted shapes of the last consecutive tracked frames
        self._gap = 1
        self._lost = False
        self._pending = None
        self._since_detect = None
        if self.smoother is not None:
            self.smoother.reset()

    def start(self, frame=None, box=None, shape=None, box_kind="landmarks"):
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
            raise ValueError("start: give a box or a shape, not both")
        if shape is not None:
            self._pending = ("shape", as_points(shape, n_points=self.model.n_points, name="shape"))
        elif box is not None:
            self._pending = ("box", self.model.shape_from_box(box, kind=box_kind))
        if frame is not None:
            return self.update(frame)
        return None

    # -- fitting ----------------------------------------------------------
    def fit_frame(self, image, start):
        """The frame-to-frame fit from `start`: one start, no regression, the tracker's levels and criteria."""
        return self.track_fitter.fit(image, initial_shape=start, criteria=self.criteria, n_starts=1, regress=False,
                                     keep_history=False)

    def _fit_full(self, image, start, n_starts):
        if self.is_aam:
            return self.full_fitter.fit(image, initial_shape=start, n_starts=n_starts, keep_history=False)
        return self.full_fitter.fit(image, initial_shape=start, keep_history=False)

    def plausible(self, result, image_shape):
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
        size = _face_scale(pts)
        if size < 8 or size > 4 * max(h, w):
            return False
        inside = np.mean((pts[:, 0] >= -1) & (pts[:, 0] <= w) & (pts[:, 1] >= -1) & (pts[:, 1] <= h))
        return bool(inside >= 0.5)

    def quality(self, result):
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
            if full.status == "diverged":
                continue
            check = self.fit_frame(frame, full.points)
            if self.plausible(check, frame.shape[:2]) and (best is None or check.residual < best.residual):
                best = check
        return best

    def _detect_starts(self, frame):
        boxes = np.asarray(self.detector(frame), dtype=np.float64).reshape(-1, 4)
        starts = []
        for box in boxes:
            if box[2] > 0 and box[3] > 0 and np.isfinite(box).all():
                starts.append(self.model.shape_from_box(box, kind=self.box_kind))
        return starts

    # -- the step -----------------------------------------------------------
    def update(self, frame):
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
                r = self.fit_frame(frame, start)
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
            r = self.fit_frame(frame, start)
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


# ---------------------------------------------------------------------------
# calibration

def calibrate_tracking(model, images, shapes, tracker=None, n_images=200, perturbation=0.03, seed=0,
                       quantile=99.0, margin=0.5, store=True, **tracker_options):
    """Measure the plausibility thresholds of a tracker's frame-to-frame fit.

    Each image is fitted twice with the tracker's settings: from its
    landmarks perturbed as between two frames (shift and scale of about
    `perturbation` of the face size, a few degrees of rotation) -- the
    positives -- and from the same start on the image rolled by half its
    size, so that the start lies on background -- the negatives. The
    residual threshold lies `margin` of the way from the positives'
    `quantile` to the negatives' ``100 - quantile`` percentile (1.1 times
    the former if they overlap); the Mahalanobis threshold is 1.5 times the
    positives' `quantile`. Images the model was not trained on give
    thresholds closer to what a video of a new person needs.

    Parameters
    ----------
    model : aam.AAM or aam.ASM
    images, shapes : sequences
        Images and their landmarks.
    tracker : Tracker, optional
        Whose settings to calibrate (default ``Tracker(model, **tracker_options)``).
    n_images : int
        At most this many images (evenly spread) are used.
    perturbation : float
    seed : int
    quantile : float
    margin : float
    store : bool
        Record the result in ``model.meta["tracking"]`` (saved with the
        model), replacing an earlier one with the same settings.

    Returns
    -------
    dict
        ``residual``, ``mahalanobis``, ``residual_typical`` (the positives'
        median) and the percentiles measured, with ``config``.
    """
    from .evaluation import face_size

    images, shapes = list(images), list(shapes)
    if len(images) != len(shapes) or not images:
        raise ValueError(f"images, shapes: expected equal non-zero lengths, got {len(images)} and {len(shapes)}")
    if tracker is None:
        tracker = Tracker(model, detector=lambda frame: np.zeros((0, 4)), **tracker_options)
    rng = np.random.default_rng(seed)
    pick = np.unique(np.linspace(0, len(images) - 1, min(int(n_images), len(images))).round().astype(int))
    pos_r, pos_m, neg_r = [], [], []
    for i in pick:
        gray = as_gray(images[i], name=f"images[{i}]")
        truth = as_points(shapes[i], n_points=model.n_points, name=f"shapes[{i}]")
        c, size = truth.mean(axis=0), face_size(truth)
        a = np.exp(rng.normal(0.0, perturbation)) * np.exp(1j * np.deg2rad(rng.normal(0.0, 100 * perturbation)))
        start = _apply_complex(truth, a, complex(*c), complex(*(c + rng.normal(0.0, perturbation, 2) * size)))
        r = tracker.fit_frame(gray, start)
        pos_r.append(r.residual)
        pos_m.append(r.mahalanobis)
        rolled = np.roll(gray, (gray.shape[0] // 2, gray.shape[1] // 2), axis=(0, 1))
        neg_r.append(tracker.fit_frame(rolled, start).residual)
    pos_r, pos_m, neg_r = np.array(pos_r), np.array(pos_m), np.array(neg_r)
    p_hi = float(np.percentile(pos_r, quantile))
    n_lo = float(np.percentile(neg_r, 100.0 - quantile))
    thr = p_hi + margin * (n_lo - p_hi) if n_lo > p_hi else 1.1 * p_hi
    entry = {
        "config": tracker.config(),
        "residual": float(thr),
        "mahalanobis": float(1.5 * np.percentile(pos_m, quantile)),
        "residual_typical": float(np.median(pos_r)),
        "positive_residual_percentile": p_hi,
        "negative_residual_percentile": n_lo,
        "positive_mahalanobis_percentile": float(np.percentile(pos_m, quantile)),
        "quantile": float(quantile),
        "n_images": int(len(pick)),
    }
    if store:
        block = model.meta.get("tracking")
        if not isinstance(block, dict):
            block = {}
        calibrations = [e for e in block.get("calibrations", []) if e.get("config") != entry["config"]]
        model.meta["tracking"] = {**block, "calibrations": calibrations + [entry]}
        tracker.thresholds = tracker._thresholds(None)
    return entry


# ---------------------------------------------------------------------------
# drawing and the whole-video loop

_STATE_COLOURS = {"tracking": (60, 220, 60), "reacquired": (0, 220, 255), "lost": (60, 60, 235),
                  "missing": (160, 160, 160)}


def draw_track(frame, result, contours=None):
    """A BGR copy of `frame` with the tracked landmarks and the state written on it.

    Green: tracking, yellow: re-acquired, red text: lost. A missing frame
    (None) gives None.
    """
    from .drawing import draw_label, draw_landmarks, to_bgr8

    if frame is None:
        return None
    out = to_bgr8(frame)
    colour = _STATE_COLOURS.get(result.state, (255, 255, 255))
    if result.points is not None:
        draw_landmarks(out, result.points, contours, colour)
    q = "" if not np.isfinite(result.quality) else f" q={result.quality:.2f}"
    return draw_label(out, f"{result.frame_index} {result.state}{q}", colour)


class _Overlay(VideoWriter):
    """The overlay video of :func:`track_video`: opened at the first frame, and a blank for a missing one."""

    def __init__(self, path, fps):
        super().__init__(path, fps, kind="overlay")

    def blank(self):
        if self.size is not None:
            w, h = self.size
            img = np.zeros((h, w, 3), np.uint8)
            cv2.putText(img, "missing", (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (160, 160, 160), 1, cv2.LINE_AA)
            self.write(img)


def csv_header(n_points):
    """The CSV header of :func:`track_video`: ``frame,state,quality,x0,y0,...``."""
    return ["frame", "state", "quality"] + [f"{a}{i}" for i in range(n_points) for a in ("x", "y")]


def track_video(model, source, out_csv=None, pts_dir=None, overlay=None, box=None, progress=True, tracker=None,
                max_frames=None, on_frame=None, **tracker_options):
    """Track a face through a video file, camera or image folder.

    Parameters
    ----------
    model : aam.AAM or aam.ASM
    source : str, path-like, int or VideoReader
        As for :func:`open_video`.
    out_csv : path, optional
        One row per frame: ``frame,state,quality,x0,y0,...,x{N-1},y{N-1}``
        (0-based pixels; coordinates and quality empty where the frame is
        lost, state ``missing`` and all empty where it could not be decoded).
    pts_dir : path, optional
        Write ``<frame:06d>.pts`` (1-based, as :func:`aam.write_pts`) for
        each frame with landmarks.
    overlay : path, optional
        Write a video (``.mp4``, ``.avi``, ...) of the frames with the
        landmarks drawn (:func:`draw_track`).
    box : (x, y, w, h), optional
        Landmark box of the face in the first frame (default: the detector).
    progress : bool
        Show a tqdm bar (frames per second).
    tracker : Tracker, optional
        Default ``Tracker(model, **tracker_options)``.
    max_frames : int, optional
        Stop after this many frames.
    on_frame : callable, optional
        Called as ``on_frame(frame, result)`` after each frame.

    Returns
    -------
    dict
        ``frames``, ``tracking``, ``reacquired``, ``lost``, ``missing``
        (counts), ``lost_fraction`` (of decoded frames), ``seconds``,
        ``fps`` (end to end: decoding, tracking and writing),
        ``fps_tracking`` (time in :meth:`Tracker.update` only),
        ``median_update_ms``, ``thresholds`` and the output paths.
    """
    reader = source if isinstance(source, VideoReader) else open_video(source)
    if tracker is None:
        if reader.fps and "fps" not in tracker_options:
            tracker_options["fps"] = reader.fps
        tracker = Tracker(model, **tracker_options)
    elif tracker_options:
        raise ValueError("track_video: give a tracker or tracker options, not both")
    if box is not None:
        tracker.start(box=box)
    else:
        tracker.reset()
    n_points = model.n_points
    contours = getattr(model, "contours", None)
    counts = {s: 0 for s in STATES}
    update_ms = []
    csv_file = writer = None
    ov = _Overlay(overlay, reader.fps or 25.0) if overlay is not None else None
    if pts_dir is not None:
        os.makedirs(pts_dir, exist_ok=True)
    if out_csv is not None:
        folder = os.path.dirname(os.fspath(out_csv))
        if folder:
            os.makedirs(folder, exist_ok=True)
        csv_file = open(out_csv, "w", newline="", encoding="utf-8")
        writer = csv.writer(csv_file)
        writer.writerow(csv_header(n_points))
    bar = None
    if progress:
        from tqdm import tqdm

        total = reader.frame_count if max_frames is None else min(max_frames, reader.frame_count or max_frames)
        bar = tqdm(total=total, desc="tracking", unit="frame")
    from .landmarks import write_pts

    t_start = time.perf_counter()
    n = 0
    try:
        for frame in reader:
            if max_frames is not None and n >= max_frames:
                break
            result = tracker.update(frame)
            n += 1
            counts[result.state] += 1
            update_ms.append(result.time_ms)
            if writer is not None:
                if result.points is not None:
                    coords = [f"{v:.3f}" for v in np.asarray(result.points).ravel().tolist()]
                else:
                    coords = [""] * (2 * n_points)
                q = f"{result.quality:.4f}" if np.isfinite(result.quality) and result.state != "missing" else ""
                writer.writerow([result.frame_index, result.state, q] + coords)
            if pts_dir is not None and result.points is not None:
                write_pts(os.path.join(pts_dir, f"{result.frame_index:06d}.pts"), result.points)
            if ov is not None:
                if frame is None:
                    ov.blank()
                else:
                    ov.write(draw_track(frame, result, contours))
            if on_frame is not None:
                on_frame(frame, result)
            if bar is not None:
                bar.update(1)
                if n % 25 == 0:
                    bar.set_postfix(lost=counts["lost"], missing=counts["missing"], refresh=False)
    finally:
        seconds = time.perf_counter() - t_start
        if bar is not None:
            bar.close()
        if csv_file is not None:
            csv_file.close()
        if ov is not None:
            ov.close()
        reader.close()
    decoded = n - counts["missing"]
    busy = sum(update_ms) / 1e3
    return {
        "source": reader.source,
        "frames": n,
        "tracking": counts["tracking"],
        "reacquired": counts["reacquired"],
        "lost": counts["lost"],
        "missing": counts["missing"],
        "lost_fraction": counts["lost"] / decoded if decoded else float("nan"),
        "seconds": seconds,
        "fps": n / seconds if seconds > 0 else float("nan"),
        "fps_tracking": n / busy if busy > 0 else float("nan"),
        "median_update_ms": float(np.median(update_ms)) if update_ms else float("nan"),
        "thresholds": dict(tracker.thresholds),
        "csv": None if out_csv is None else os.fspath(out_csv),
        "pts_dir": None if pts_dir is None else os.fspath(pts_dir),
        "overlay": None if overlay is None else os.fspath(overlay),
    }
