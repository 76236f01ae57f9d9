"""Calibrating a tracker's loss thresholds on landmarked images.

Examples
--------
>>> images, shapes = aam.synthetic.make_dataset(20, seed=1)
>>> model = aam.AAM.train(images, shapes, detector=False, start_regression={"n_samples": 2})
>>> entry = calibrate_tracking(model, images, shapes, n_images=10)
>>> bool(entry["residual_typical"] < entry["residual"]), model.meta["tracking"]["calibrations"][0] is entry
(True, True)
"""

from __future__ import annotations

import inspect

import numpy as np

from ..errors import ParameterError, ParameterTypeError
from ..evaluation import face_size
from ..geometry import apply_similarity
from ..validation import as_bool, as_count, as_gray, as_number, as_points
from .tracker import Tracker

__all__ = ["calibrate_tracking", "TRACKER_OPTIONS"]

#: The options a :class:`Tracker` takes (its parameters after the model), which `tracker_options` may give.
TRACKER_OPTIONS = tuple(list(inspect.signature(Tracker).parameters)[1:])


def calibrate_tracking(model, images, shapes, *, tracker: Tracker | None = None, n_images: int = 200,
                       perturbation: float = 0.03, seed: int = 0, quantile: float = 99.0, margin: float = 0.5,
                       store: bool = True, **tracker_options) -> dict:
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
    pick = np.unique(np.linspace(0, len(images) - 1, min(n_images, len(images))).round().astype(int))
    pos_r, pos_m, neg_r = [], [], []
    for i in pick:
        gray = as_gray(images[i], name=f"images[{i}]")
        truth = as_points(shapes[i], n_points=model.n_points, name=f"shapes[{i}]")
        c, size = truth.mean(axis=0), face_size(truth)
        a = np.exp(rng.normal(0.0, perturbation)) * np.exp(1j * np.deg2rad(rng.normal(0.0, 100 * perturbation)))
        shift = rng.normal(0.0, perturbation, 2) * size
        start = apply_similarity(truth - c, (a.real, a.imag, 0.0, 0.0)) + c + shift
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
