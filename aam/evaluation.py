"""Accuracy measures for landmark fitting (DESIGN.md conventions).

The normalised point error is the mean point-to-point distance divided by
the face size: the mean of the width and height of the ground truth's
landmark bounding box (menpo's convention). For 68-point faces the
inter-ocular variant divides by the distance between the outer eye corners
(points 36 and 45, 0-based).

Examples
--------
>>> truth = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 50.0], [0.0, 50.0]])
>>> bounding_box(truth).tolist(), float(face_size(truth))
([0.0, 0.0, 100.0, 50.0], 75.0)
>>> normalised_error(truth + [3.0, 4.0], truth)          # 5 pixels off, face size 75
0.0666...
>>> summarise_errors([0.01, 0.02, 0.09])
{'n': 3, 'mean': 0.04, 'median': 0.02, 'failure_rate': 0.333...}
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from .errors import AAMError, ParameterError, ParameterIndexError, ShapeError
from .files import check_path, short_repr
from .geometry import fit_similarity
from .jsonfile import read_json_file
from .progress import progress as progress_bar
from .shape_model import ShapeModel
from .validation import as_count, as_points

__all__ = [
    "bounding_box",
    "face_size",
    "point_errors",
    "normalised_error",
    "interocular_error",
    "ced_curve",
    "summarise_errors",
    "perturbed_box",
    "read_boxes",
    "shifted_start",
    "convergence_experiment",
    "FAILURE_THRESHOLD",
]

#: A fit whose normalised error is above this counts as failed (the failure rate of DESIGN.md).
FAILURE_THRESHOLD = 0.05


def bounding_box(points: ArrayLike) -> np.ndarray:
    """``(x, y, w, h)`` of the landmark bounding box (0-based, as floats).

    Examples
    --------
    >>> bounding_box([[10, 20], [40, 25], [30, 60]]).tolist()
    [10.0, 20.0, 30.0, 40.0]
    """
    points = as_points(points)
    lo, hi = points.min(axis=0), points.max(axis=0)
    return np.array([lo[0], lo[1], hi[0] - lo[0], hi[1] - lo[1]])


def face_size(points: ArrayLike) -> float:
    """Mean of the width and height of the landmark bounding box."""
    _, _, w, h = bounding_box(points)
    return 0.5 * (w + h)


def point_errors(points: ArrayLike, ground_truth: ArrayLike) -> np.ndarray:
    """Per-point Euclidean distances between two ``(N, 2)`` point sets."""
    gt = as_points(ground_truth, name="ground_truth")
    pts = as_points(points, n_points=len(gt), name="points")
    return np.linalg.norm(pts - gt, axis=1)


def normalised_error(points: ArrayLike, ground_truth: ArrayLike) -> float:
    """Mean point-to-point error over the ground truth's face size (:func:`face_size`).

    Raises
    ------
    ShapeError
        When the point sets differ in size, or the ground truth's box is degenerate.
    """
    size = face_size(ground_truth)
    if size <= 0:
        raise ShapeError("ground_truth: degenerate (zero-size) landmark box")
    return float(point_errors(points, ground_truth).mean() / size)


def interocular_error(points: ArrayLike, ground_truth: ArrayLike, *, left: int = 36, right: int = 45) -> float:
    """Mean point-to-point error over the outer-eye-corner distance (68-point faces).

    Parameters
    ----------
    points, ground_truth : (N, 2) array_like
    left, right : int
        0-based indices of the outer eye corners (36 and 45 in the iBUG markup).

    Examples
    --------
    >>> truth = np.array([[0.0, 0.0], [40.0, 0.0], [20.0, 30.0]])
    >>> interocular_error(truth + [0.0, 2.0], truth, left=0, right=1)   # 2 pixels off, eyes 40 apart
    0.05
    """
    gt = as_points(ground_truth, name="ground_truth")
    for name, index in (("left", left), ("right", right)):
        if not -len(gt) <= index < len(gt):
            raise ParameterIndexError(f"{name}: point {index} out of range for {len(gt)} points")
    d = np.linalg.norm(gt[left] - gt[right])
    if d <= 0:
        raise ShapeError("ground_truth: eye corners coincide")
    return float(point_errors(points, gt).mean() / d)


def _as_errors(errors):
    """`errors` as a flat float64 array, or `ParameterError`."""
    try:
        return np.asarray(errors, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"errors: expected a sequence of numbers, got {errors!r}") from None


def ced_curve(errors: ArrayLike, *, max_error: float = 0.1, n_bins: int = 101) -> tuple[np.ndarray, np.ndarray]:
    """Cumulative error distribution: ``(thresholds, fraction of fits below each)``.

    Parameters
    ----------
    errors : sequence of float
        Normalised errors, one per fit.
    max_error : float
        Last threshold; the thresholds are ``n_bins`` steps from 0 to it.
    n_bins : int

    Examples
    --------
    >>> t, frac = ced_curve([0.01, 0.03, 0.2], max_error=0.04, n_bins=5)
    >>> t.tolist(), frac.round(3).tolist()
    ([0.0, 0.01, 0.02, 0.03, 0.04], [0.0, 0.333, 0.333, 0.667, 0.667])
    """
    errors = _as_errors(errors)
    n_bins = as_count(n_bins, "n_bins")
    thresholds = np.linspace(0, max_error, n_bins)
    if errors.size == 0:
        return thresholds, np.zeros(n_bins)
    return thresholds, np.mean(errors[None, :] <= thresholds[:, None], axis=1)


def summarise_errors(errors: ArrayLike, *, threshold: float = FAILURE_THRESHOLD) -> dict[str, float]:
    """Mean, median, failure rate (error > `threshold`) and count of a set of errors.

    Returns
    -------
    dict
        ``{"n", "mean", "median", "failure_rate"}``; NaN statistics for no errors.
    """
    e = _as_errors(errors)
    if e.size == 0:
        return {"n": 0, "mean": float("nan"), "median": float("nan"), "failure_rate": float("nan")}
    return {"n": int(e.size), "mean": float(e.mean()), "median": float(np.median(e)),
            "failure_rate": float(np.mean(e > threshold))}


def perturbed_box(points: ArrayLike, rng: np.random.Generator, scale_sigma: float = 0.1,
                  shift_sigma: float = 0.05) -> np.ndarray:
    """The landmark box of `points`, scaled by a log-normal factor and shifted
    by a normal offset (in units of the box size): the evaluation protocol's start.

    Parameters
    ----------
    points : (N, 2) array_like
        Ground-truth landmarks.
    rng : numpy.random.Generator
        Three draws are taken from it: the same generator state gives the same box.
    scale_sigma : float
        Standard deviation of the log of the scale factor.
    shift_sigma : float
        Standard deviation of the centre's shift, in box widths / heights.

    Returns
    -------
    (4,) ndarray
        ``(x, y, w, h)``.

    Examples
    --------
    >>> truth = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 50.0], [0.0, 50.0]])
    >>> perturbed_box(truth, np.random.default_rng(0)).round(1).tolist()
    [-1.3, 1.3, 101.3, 50.6]
    >>> perturbed_box(truth, np.random.default_rng(0), 0.0, 0.0).tolist()    # no perturbation
    [0.0, 0.0, 100.0, 50.0]
    """
    x, y, w, h = bounding_box(points)
    s = np.exp(rng.normal(0.0, scale_sigma))
    cx, cy = x + w / 2 + rng.normal(0, shift_sigma) * w, y + h / 2 + rng.normal(0, shift_sigma) * h
    return np.array([cx - s * w / 2, cy - s * h / 2, s * w, s * h])


def read_boxes(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read a boxes JSON file: ``{"boxes": {name: [x, y, w, h]}}`` or ``{name: [x, y, w, h]}``.

    Names are image file names; they are also reachable by stem.

    Raises
    ------
    AAMError
        Naming `path`, when it is missing, not a regular file, past ``MAX_TEXT_BYTES``, not
        UTF-8 text, not JSON (or nested deeper than ``MAX_JSON_DEPTH``, or with numbers longer
        than ``MAX_NUMBER_DIGITS``), or holds a box that is not four finite numbers with a
        positive width and height.

    Examples
    --------
    >>> import json, os, tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = os.path.join(folder, "boxes.json")
    ...     with open(path, "w") as f:
    ...         json.dump({"boxes": {"face_0000.jpg": [80, 40, 120, 110]}}, f)
    ...     boxes = read_boxes(path)
    >>> boxes["face_0000.jpg"].tolist(), boxes["face_0000"].tolist()
    ([80.0, 40.0, 120.0, 110.0], [80.0, 40.0, 120.0, 110.0])
    """
    path = check_path(path)

    def error(message, line=None):
        return AAMError(f"{path}{'' if line is None else f', line {line}'}: {message}")

    raw = read_json_file(path, kind="a boxes file", error=error, missing="no such boxes file")
    table = raw.get("boxes", raw) if isinstance(raw, dict) else None
    if not isinstance(table, dict):
        raise AAMError(f"{path}: expected an object of name -> [x, y, w, h]")
    boxes = {}
    for name, box in table.items():
        b = _box(box)
        if b is None:
            raise AAMError(f"{path}: box of {short_repr(name)} is not a valid [x, y, w, h]: {short_repr(box)}")
        boxes[name] = b
        boxes.setdefault(os.path.splitext(name)[0], b)
    return boxes


def _box(value):
    """A boxes file's ``[x, y, w, h]`` as a float64 array, or None unless it is four finite numbers
    with a positive width and height."""
    if not (isinstance(value, list) and len(value) == 4):
        return None
    try:
        x, y, w, h = (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan for v in value)
    except OverflowError:                      # an integer beyond float64
        return None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
        return None
    return np.array([x, y, w, h])


def shifted_start(shape_model: ShapeModel, truth: ArrayLike, magnitude: float, rng: np.random.Generator, *,
                  relation: object = None) -> np.ndarray:
    """A start for convergence experiments: the mean shape fitted to the
    ground truth (a similarity), moved by `magnitude` face sizes in a random
    direction and scaled by ``exp(+-magnitude)``.

    Parameters
    ----------
    shape_model : ShapeModel
    truth : (N, 2) array_like
        Ground-truth landmarks of the image.
    magnitude : float
        Size of the perturbation (0: the mean shape at the ground truth's pose).
    rng : numpy.random.Generator
    relation : optional
        Not used.

    Examples
    --------
    >>> data = aam.load_dataset("data/synthetic/train")
    >>> sm = aam.ShapeModel.train(data.shapes)
    >>> start = shifted_start(sm, data.shapes[0], 0.0, np.random.default_rng(0))
    >>> bool(normalised_error(start, data.shapes[0]) < 0.05)
    True
    """
    size = face_size(truth)
    a, b, tx, ty = fit_similarity(shape_model.mean, truth)
    angle = rng.uniform(0, 2 * np.pi)
    shift = magnitude * size * np.array([np.cos(angle), np.sin(angle)])
    scale = np.exp(magnitude * rng.choice([-1.0, 1.0]))
    mean = shape_model.mean
    return (mean @ np.array([[a, b], [-b, a]])) * scale + np.array([tx, ty]) + shift


def convergence_experiment(model: Any, images: Sequence[np.ndarray], shapes: Sequence[ArrayLike],
                           magnitudes: Sequence[float], methods: dict[str, dict | tuple], *, n_trials: int = 1,
                           seed: int = 0, thresholds: Sequence[float] = (0.02,), fit_options: dict | None = None,
                           progress: bool = False) -> dict:
    """Fraction of fits converging (final error below a threshold) from growing perturbations.

    In the manner of Matthews & Baker (2004): for each magnitude, every
    image is fitted from `n_trials` starts perturbed by that many face sizes
    (see :func:`shifted_start`); the same starts for every method.

    `methods` maps a name to fit options for `model`, or to a pair
    ``(other_model, options)`` to compare another model (an ASM, say) from
    the same starts.

    Parameters
    ----------
    model : AAM or ASM
        Its ``shape_model`` places the starts (:func:`shifted_start`).
    images : sequence of ndarray
    shapes : sequence of (N, 2) array_like
        The ground truth of each image.
    magnitudes : sequence of float
        Perturbations, in face sizes.
    methods : dict
        Name -> fit options (or ``(other_model, options)``).
    n_trials : int
        Starts per image and magnitude.
    seed : int
        Seed of the starts.
    thresholds : sequence of float
        A fit has converged when its final normalised error is below.
    fit_options : dict, optional
        Options common to every method of `model`.
    progress : bool
        Show a progress bar.

    Returns
    -------
    dict
        ``"magnitudes"``, ``"thresholds"``, ``"errors"`` (``{method: [[final
        errors] per magnitude]}``) and ``"converged"`` (``{threshold:
        {method: [fraction per magnitude]}}``).

    Examples
    --------
    >>> data = aam.load_dataset("data/synthetic/train")
    >>> model = aam.AAM.train(data.images[:20], data.shapes[:20], detector=False,
    ...                       start_regression={"n_samples": 2})
    >>> result = convergence_experiment(model, data.images[:2], data.shapes[:2], [0.0, 0.1],
    ...                                 {"poic": {"method": "poic", "n_starts": 1}}, thresholds=(0.05,))
    >>> result["magnitudes"], len(result["converged"][0.05]["poic"])
    ([0.0, 0.1], 2)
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
