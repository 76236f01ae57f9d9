"""Calibrating a tracker's loss and doubt thresholds on landmarked images.

Examples
--------
>>> images, shapes = aam.synthetic.make_dataset(20, seed=1)
>>> model = aam.AAM.train(images, shapes, detector=False, start_regression={"n_samples": 2})
>>> entry = calibrate_tracking(model, images, shapes, n_images=10)
>>> bool(entry["residual_typical"] < entry["residual"]), model.meta["tracking"]["calibrations"][0] is entry
(True, True)
>>> bool(0.0 < entry["quality_doubt"] < 1.0), len(entry["point_typical"])
(True, 68)
"""

from __future__ import annotations

import inspect

import numpy as np

from ..errors import ParameterError, ParameterTypeError

from ..errors import FitError
from ..evaluation import face_size, normalised_error
from ..geometry import apply_similarity
from ..landmarks.dataset import evenly_spread
from ..validation import as_bool, as_count, as_gray, as_number, as_points
from .confidence import PointConfidence
from .tracker import Tracker, quality_score, stored_config

#: A calibration fit with an error (in face sizes) of at most this is good, above BAD_ERROR wrong.
GOOD_ERROR = 0.05
BAD_ERROR = 0.08

__all__ = ["calibrate_tracking", "calibration_picks", "TRACKER_OPTIONS"]

#: The options a :class:`Tracker` takes (its parameters after the model), which `tracker_options` may give.
TRACKER_OPTIONS = tuple(list(inspect.signature(Tracker).parameters)[1:])


def calibration_picks(n: int, n_images: int = 200) -> np.ndarray:
    """The indices of the images :func:`calibrate_tracking` fits of `n`: at most `n_images`, evenly spread.

    >>> calibration_picks(10, 4).tolist()
    [0, 3, 6, 9]
    """
    return evenly_spread(n, n_images)


def calibrate_tracking(model, images, shapes, *, tracker: Tracker | None = None, n_images: int = 200,
                       perturbation: float = 0.03, seed: int = 0, quantile: float = 99.0, margin: float = 0.5,
                       store: bool = True, n_displaced: int = 2, displacement: float = 0.15,
                       false_alarm: float = 0.02, **tracker_options) -> dict:
    """Measure the plausibility and doubt thresholds of a tracker's frame-to-frame fit.

    Each image is fitted with the tracker's settings: from its landmarks
    perturbed as between two frames (shift and scale of about
    `perturbation` of the face size, a few degrees of rotation) -- the
    positives --, from the same start on the image rolled by half its
    size, so that the start lies on background -- the negatives --, and
    `n_displaced` times from starts displaced by about `displacement` face
    sizes (and as much scale, ten times as many degrees of rotation), which
    end either on the face or in a wrong place -- the displaced fits. The
    residual threshold lies `margin` of the way from the positives'
    `quantile` to the negatives' ``100 - quantile`` percentile (1.1 times
    the former if they overlap); the Mahalanobis threshold is 1.5 times the
    positives' `quantile`, its typical value their median.

    The doubt level ``quality_doubt`` is the quality
    (:func:`~aam.tracking.tracker.quality_score`) below which only
    `false_alarm` of the good fits (positives and displaced fits with an
    error of at most :data:`GOOD_ERROR` face sizes) fall; the entry records
    the share of wrong fits (error above :data:`BAD_ERROR`) below it
    (``bad_caught``) and the rank correlation of quality and error. The
    per-point confidence levels (:mod:`.confidence`) are the per-point
    residuals' medians over the positives (``point_typical``) and the
    negatives (``point_unrelated``).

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
    n_displaced : int
    displacement : float
    false_alarm : float
    store : bool
        Record the result in ``model.meta["tracking"]`` (saved with the
        model), replacing an earlier one with the same settings.

    Returns
    -------
    dict
        ``residual``, ``mahalanobis``, ``residual_typical`` (the positives'
        median), ``mahalanobis_typical``, ``quality_doubt``, ``point_typical``,
        ``point_unrelated``, the percentiles and rates measured, with ``config``.
    """
    try:
        images, shapes = list(images), list(shapes)
    except TypeError:
        raise ParameterTypeError("images, shapes: expected sequences") from None
    if len(images) != len(shapes) or not images:
        raise ParameterError(f"images, shapes: expected equal non-zero lengths, got {len(images)} and {len(shapes)}")
    n_images = as_count(n_images, "n_images", minimum=1)
    perturbation = as_number(perturbation, "perturbation", 0.0)
    if not isinstance(seed, np.random.Generator):
        seed = as_count(seed, "seed")
    quantile = as_number(quantile, "quantile", 0.0, 100.0, open_minimum=True)
    margin = as_number(margin, "margin", 0.0, 1.0)
    n_displaced = as_count(n_displaced, "n_displaced")
    displacement = as_number(displacement, "displacement", 0.0)
    false_alarm = as_number(false_alarm, "false_alarm", 0.0, 0.5, open_minimum=True)
    store = as_bool(store, "store")
    unknown = sorted(set(tracker_options) - set(TRACKER_OPTIONS))
    if unknown:
        raise ParameterError(f"tracker_options: unknown {', '.join(unknown)}; a Tracker takes {', '.join(TRACKER_OPTIONS)}")
    if tracker is None:
        tracker = Tracker(model, **{"detector": lambda frame: np.zeros((0, 4)), **tracker_options})
    elif not isinstance(tracker, Tracker):
        raise ParameterTypeError(f"tracker: expected an aam.tracking.Tracker, got {type(tracker).__name__}")
    elif tracker_options:
        raise ParameterError("tracker, tracker_options: give a tracker or its options, not both")
    elif tracker.model is not model:
        raise ParameterError("tracker: it tracks another model")
    rng = np.random.default_rng(seed)
    pick = calibration_picks(len(images), n_images)
    pos_r, pos_m, neg_r, pos_pts, neg_pts = [], [], [], [], []
    fits = []                   # (residual, mahalanobis, error) of the positives and the displaced fits
    scorer = PointConfidence(tracker.track_fitter) if tracker.is_aam else None

    def perturbed(truth, amount):
        c, size = truth.mean(axis=0), face_size(truth)
        a = np.exp(rng.normal(0.0, amount)) * np.exp(1j * np.deg2rad(rng.normal(0.0, 100 * amount)))
        shift = rng.normal(0.0, amount, 2) * size
        return apply_similarity(truth - c, (a.real, a.imag, 0.0, 0.0)) + c + shift

    for i in pick:
        gray = as_gray(images[i], name=f"images[{i}]")
        truth = as_points(shapes[i], n_points=model.n_points, name=f"shapes[{i}]")
        start = perturbed(truth, perturbation)
        r = tracker.fit_frame(gray, start)
        pos_r.append(r.residual)
        pos_m.append(r.mahalanobis)
        fits.append((r.residual, r.mahalanobis, normalised_error(r.points, truth)))
        rolled = np.roll(gray, (gray.shape[0] // 2, gray.shape[1] // 2), axis=(0, 1))
        neg = tracker.fit_frame(rolled, start)
        neg_r.append(neg.residual)
        if scorer is not None:
            pos_pts.append(_point_residuals(scorer, gray, r.points))
            neg_pts.append(_point_residuals(scorer, rolled, neg.points))
        for _ in range(n_displaced):
            try:
                d = tracker.fit_frame(gray, perturbed(truth, displacement))
            except FitError:            # the start left the image
                continue
            fits.append((d.residual, d.mahalanobis, normalised_error(d.points, truth)))
    pos_r, pos_m, neg_r = np.array(pos_r), np.array(pos_m), np.array(neg_r)
    p_hi = float(np.percentile(pos_r, quantile))
    n_lo = float(np.percentile(neg_r, 100.0 - quantile))
    thr = p_hi + margin * (n_lo - p_hi) if n_lo > p_hi else 1.1 * p_hi
    entry = {
        "config": tracker.config(),
        "residual": float(thr),
        "mahalanobis": float(1.5 * np.percentile(pos_m, quantile)),
        "residual_typical": float(np.median(pos_r)),
        "mahalanobis_typical": float(np.median(pos_m)),
        "positive_residual_percentile": p_hi,
        "negative_residual_percentile": n_lo,
        "positive_mahalanobis_percentile": float(np.percentile(pos_m, quantile)),
        "quantile": float(quantile),
        "n_images": int(len(pick)),
    }
    fits = np.array(fits, dtype=np.float64).reshape(-1, 3)
    quality = np.array([quality_score(r, m, entry) for r, m, _ in fits])
    error = fits[:, 2]
    good, bad = quality[error <= GOOD_ERROR], quality[error > BAD_ERROR]
    doubt = float(np.percentile(good, 100.0 * false_alarm)) if len(good) else 0.5
    entry.update({
        "quality_doubt": doubt,
        "false_alarm": float(false_alarm),
        "bad_caught": float(np.mean(bad < doubt)) if len(bad) else float("nan"),
        "n_good_fits": int(len(good)),
        "n_bad_fits": int(len(bad)),
        "quality_error_spearman": _spearman(quality, error) if len(fits) > 2 else float("nan"),
    })
    if pos_pts:
        entry["point_typical"] = np.nanmedian(np.array(pos_pts), axis=0).tolist()
        entry["point_unrelated"] = np.nanmedian(np.array(neg_pts), axis=0).tolist()
    if store:
        block = model.meta.get("tracking")
        if not isinstance(block, dict):
            block = {}
        calibrations = [e for e in block.get("calibrations", [])
                        if stored_config(e.get("config"), entry["config"]) != entry["config"]]
        model.meta["tracking"] = {**block, "calibrations": calibrations + [entry]}
        tracker.thresholds = tracker._thresholds(None)
    return entry


def _point_residuals(scorer, image, points):
    """Per-point residuals of `points` on `image`, NaN where they cannot be sampled."""
    try:
        return scorer.residuals(image, points)
    except FitError:
        return np.full(len(points), np.nan)


def _spearman(x, y) -> float:
    """Spearman's rank correlation of `x` and `y` (scipy.stats, imported here: it takes 1.3 s to import,
    which every command that imports the tracker would pay)."""
    from scipy.stats import spearmanr
    return float(spearmanr(x, y)[0])
