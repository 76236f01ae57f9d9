"""Accuracy measures for landmark fitting (DESIGN.md conventions).

The normalised point error is the mean point-to-point distance divided by
the face size: the mean of the width and height of the ground truth's
landmark bounding box (menpo's convention). For 68-point faces the
inter-ocular variant divides by the distance between the outer eye corners
(points 36 and 45, 0-based).
"""

from __future__ import annotations

import json
import os

import numpy as np

from .errors import AAMError, ShapeError
from .geometry import fit_similarity
from .progress import progress as progress_bar
from .validation import as_points

__all__ = [
    "bounding_box",
    "face_size",
    "point_errors",
    "normalised_error",
    "interocular_error",
    "ced_curve",
    "summarise_errors",
    "perturbed_box",
    "FAILURE_THRESHOLD",
]

FAILURE_THRESHOLD = 0.05


def bounding_box(points):
    """``(x, y, w, h)`` of the landmark bounding box (0-based, as floats)."""
    points = as_points(points)
    lo, hi = points.min(axis=0), points.max(axis=0)
    return np.array([lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]])


def face_size(points):
    """Mean of the width and height of the landmark bounding box."""
    _, _, w, h = bounding_box(points)
    return 0.5 * (w + h)


def point_errors(points, ground_truth):
    """Per-point Euclidean distances between two ``(N, 2)`` point sets."""
    gt = as_points(ground_truth, name="ground_truth")
    pts = as_points(points, n_points=len(gt), name="points")
    return np.linalg.norm(pts - gt, axis=1)


def normalised_error(points, ground_truth):
    """Mean point-to-point error over the ground truth's face size."""
    size = face_size(ground_truth)
    if size <= 0:
        raise ShapeError("ground_truth: degenerate (zero-size) landmark box")
    return float(point_errors(points, ground_truth).mean() / size)


def interocular_error(points, ground_truth, left=36, right=45):
    """Mean point-to-point error over the outer-eye-corner distance (68-point faces)."""
    gt = as_points(ground_truth, name="ground_truth")
    d = np.linalg.norm(gt[left] - gt[right])
    if d <= 0:
        raise ShapeError("ground_truth: eye corners coincide")
    return float(point_errors(points, gt).mean() / d)


def ced_curve(errors, max_error=0.1, n_bins=101):
    """Cumulative error distribution: ``(thresholds, fraction of fits below each)``."""
    errors = np.asarray(errors, dtype=np.float64)
    thresholds = np.linspace(0, max_error, n_bins)
    if errors.size == 0:
        return thresholds, np.zeros(n_bins)
    return thresholds, np.mean(errors[None, :] <= thresholds[:, None], axis=1)


def summarise_errors(errors, threshold=FAILURE_THRESHOLD):
    """Mean, median, failure rate (error > `threshold`) and count of a set of errors."""
    e = np.asarray(errors, dtype=np.float64)
    if e.size == 0:
        return {"n": 0, "mean": float("nan"), "median": float("nan"), "failure_rate": float("nan")}
    return {"n": int(e.size), "mean": float(e.mean()), "median": float(np.median(e)),
            "failure_rate": float(np.mean(e > threshold))}


def perturbed_box(points, rng, scale_sigma=0.1, shift_sigma=0.05):
    """The landmark box of `points`, scaled by a log-normal factor and shifted
    by a normal offset (in units of the box size): the evaluation protocol's start."""
    x, y, w, h = bounding_box(points)
    s = np.exp(rng.normal(0.0, scale_sigma))
    cx, cy = x + w / 2 + rng.normal(0, shift_sigma) * w, y + h / 2 + rng.normal(0, shift_sigma) * h
    return np.array([cx - s * w / 2, cy - s * h / 2, s * w, s * h])


def read_boxes(path):
    """Read a boxes JSON file: ``{"boxes": {name: [x, y, w, h]}}`` or ``{name: [x, y, w, h]}``.

    Names are image file names; they are also reachable by stem.
    """
    try:
        with open(path, encoding="utf-8") as f:
            raw = json.load(f)
    except OSError as exc:
        raise AAMError(f"{path}: cannot read boxes file ({exc})") from None
    except ValueError as exc:
        raise AAMError(f"{path}: not valid JSON ({exc})") from None
    table = raw.get("boxes", raw) if isinstance(raw, dict) else None
    if not isinstance(table, dict):
        raise AAMError(f"{path}: expected an object of name -> [x, y, w, h]")
    boxes = {}
    for name, box in table.items():
        try:
            b = np.asarray(box, dtype=np.float64)
        except (TypeError, ValueError):
            b = np.zeros(0)
        if b.shape != (4,) or not np.all(np.isfinite(b)) or b[2] <= 0 or b[3] <= 0:
            raise AAMError(f"{path}: box of {name!r} is not a valid [x, y, w, h]: {box!r}")
        boxes[name] = b
        boxes.setdefault(os.path.splitext(name)[0], b)
    return boxes


def shifted_start(shape_model, truth, magnitude, rng, relation=None):
    """A start for convergence experiments: the mean shape fitted to the
    ground truth's box, moved by `magnitude` face sizes in a random direction
    and scaled by ``exp(+-magnitude)``."""
    size = face_size(truth)
    a, b, tx, ty = fit_similarity(shape_model.mean, truth)
    angle = rng.uniform(0, 2 * np.pi)
    shift = magnitude * size * np.array([np.cos(angle), np.sin(angle)])
    scale = np.exp(magnitude * rng.choice([-1.0, 1.0]))
    mean = shape_model.mean
    return (mean @ np.array([[a, b], [-b, a]])) * scale + np.array([tx, ty]) + shift


def convergence_experiment(model, images, shapes, magnitudes, methods, n_trials=1, seed=0,
                           thresholds=(0.02,), fit_options=None, progress=False):
    """Fraction of fits converging (final error below a threshold) from growing perturbations.

    In the manner of Matthews & Baker (2004): for each magnitude, every
    image is fitted from `n_trials` starts perturbed by that many face sizes
    (see :func:`shifted_start`); the same starts for every method.

    `methods` maps a name to fit options for `model`, or to a pair
    ``(other_model, options)`` to compare another model (an ASM, say) from
    the same starts.

    Returns
    -------
    dict
        ``"magnitudes"``, ``"thresholds"``, ``"errors"`` (``{method: [[final
        errors] per magnitude]}``) and ``"converged"`` (``{threshold:
        {method: [fraction per magnitude]}}``).
    """
    fit_options = fit_options or {}
    rng = np.random.default_rng(seed)
    starts = [[[shifted_start(model.shape_model, gt, m, rng) for _ in range(n_trials)] for gt in shapes]
              for m in magnitudes]
    bar = progress_bar(total=len(methods) * len(magnitudes) * len(shapes) * n_trials, desc="convergence",
                       enabled=progress, unit="fit")
    errors = {}
    for name, options in methods.items():
        fitter, options = options if isinstance(options, tuple) else (model, {**fit_options, **options})
        errors[name] = []
        for per_image in starts:
            e = []
            for image, gt, trials in zip(images, shapes, per_image):
                for start in trials:
                    r = fitter.fit(image, initial_shape=start, keep_history=False, **options)
                    e.append(normalised_error(r.points, gt))
                    bar.update(1)
            errors[name].append(e)
    bar.close()
    converged = {float(t): {name: [float(np.mean(np.array(e) < t)) for e in per_mag]
                            for name, per_mag in errors.items()} for t in thresholds}
    return {"magnitudes": [float(m) for m in magnitudes], "thresholds": [float(t) for t in thresholds],
            "errors": errors, "converged": converged}
