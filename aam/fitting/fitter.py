"""Coarse-to-fine fitting of an AAM to an image."""

import time

import cv2
import numpy as np

from ..errors import FitError
from ..features import compute_features
from ..procrustes import _fit_similarity
from ..texture_model import normalise_texture
from ..validation import as_gray, as_points
from .algorithms import ALGORITHMS, LevelData
from .result import FitResult

__all__ = ["fit", "parse_criteria", "DEFAULT_CRITERIA"]

DEFAULT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.02)


def parse_criteria(criteria):
    """``(max_iter, eps)`` from an OpenCV criteria tuple ``(type, max_iter, eps)``.

    `eps` is the mean landmark motion, in reference-frame pixels, below
    which a level stops.
    """
    if criteria is None:
        criteria = DEFAULT_CRITERIA
    try:
        kind, max_iter, eps = criteria
        kind, max_iter, eps = int(kind), int(max_iter), float(eps)
    except (TypeError, ValueError):
        raise ValueError(f"criteria: expected (type, max_iter, eps), got {criteria!r}") from None
    use_count = bool(kind & cv2.TERM_CRITERIA_COUNT)
    use_eps = bool(kind & cv2.TERM_CRITERIA_EPS)
    if not (use_count or use_eps):
        raise ValueError("criteria: type must include TERM_CRITERIA_COUNT and/or TERM_CRITERIA_EPS")
    if use_count and max_iter < 0:
        raise ValueError(f"criteria: max_iter must be >= 0, got {max_iter}")
    if use_eps and not eps > 0:
        raise ValueError(f"criteria: eps must be > 0, got {eps}")
    return (max_iter if use_count else 1000), (eps if use_eps else 0.0)


def _level_view(gray, shape, ref_scale, model_mean, features):
    """Crop around `shape` and downscale so the face matches the frame's resolution.

    Returns the feature image and the map ``p_level = (p - offset + 0.5) * f - 0.5``.
    """
    a, b, _, _ = _fit_similarity(model_mean, shape)
    scale = float(np.hypot(a, b))
    f = min(1.0, ref_scale / max(scale, 1e-9))
    h, w = gray.shape
    lo, hi = shape.min(axis=0), shape.max(axis=0)
    pad = 0.6 * (hi - lo).max() + 8
    x0, y0 = int(max(0, np.floor(lo[0] - pad))), int(max(0, np.floor(lo[1] - pad)))
    x1, y1 = int(min(w, np.ceil(hi[0] + pad) + 1)), int(min(h, np.ceil(hi[1] + pad) + 1))
    if x1 - x0 < 2 or y1 - y0 < 2:          # shape (almost) entirely off the image
        x0, y0, x1, y1 = 0, 0, w, h
    crop = gray[y0:y1, x0:x1]
    if f < 0.999:
        nw, nh = max(2, int(round((x1 - x0) * f))), max(2, int(round((y1 - y0) * f)))
        crop = cv2.resize(crop, (nw, nh), interpolation=cv2.INTER_AREA)
        fx = np.array([nw / (x1 - x0), nh / (y1 - y0)])
    else:
        fx = np.array([1.0, 1.0])
    return compute_features(crop, features), np.array([x0, y0], float), fx


def _level_fit(algo, feat, s, c, max_iter, eps, ref_scale, to_image=None):
    """Iterate one level's update rule from shape `s` (level coordinates).

    Returns ``(s, c, pose, state, n_iter, status, costs, history)``; `history`
    holds image-coordinate shapes when `to_image` maps level to image.
    """
    d = algo.d
    c, pose = d.project_shape(s, c)
    s = d.shape_of(c, pose)
    tex, _ = normalise_texture(d.warp.sample(feat, s))
    state = algo.start(tex.ravel())
    costs, history = [], []
    status, it = "max_iter", 0
    for it in range(1, max_iter + 1):
        delta, cost, state = algo.step(tex.ravel(), c, state)
        s_new = d.compose(s, delta)
        if not np.all(np.isfinite(s_new)):
            status = "diverged"
            break
        c_new, pose_new = d.project_shape(s_new, c)
        scale_new = np.hypot(pose_new[0], pose_new[1])
        if (not np.all(np.isfinite(c_new)) or not 0.2 * ref_scale < scale_new < 5 * ref_scale
                or np.abs(c_new).max() > 10):
            status = "diverged"
            break
        c, pose = np.clip(c_new, -4, 4), pose_new
        s_new = d.shape_of(c, pose)
        moved = float(np.mean(np.linalg.norm(s_new - s, axis=1))) * ref_scale / scale_new
        s = s_new
        costs.append(cost)
        if to_image is not None:
            history.append(to_image(s))
        if moved < eps:
            status = "converged"
            break
        tex, _ = normalise_texture(d.warp.sample(feat, s))
    return s, c, pose, state, it, status, costs, history


def _residual(algo, feat, s, state):
    """RMS texture residual at `s` after the appearance model's best fit, and `b`."""
    d = algo.d
    tex, _ = normalise_texture(d.warp.sample(feat, s))
    tex = tex.ravel()
    b = algo.appearance(tex, state) if state is not None else d.A @ (tex - d.template)
    r = tex - d.template - d.A.T @ b
    return float(np.sqrt(np.mean(r * r))), b


def start_offsets(n_starts):
    """Similarity offsets ``(dx, dy, scale)`` (shift in face sizes) of a multi-start search.

    1 start is the given one; 9 adds the 8 neighbours on a grid of +-8% of
    the face size; 27 does the same at scales 0.9, 1 and 1.1.
    """
    if n_starts <= 1:
        return [(0.0, 0.0, 1.0)]
    grid = [(dx, dy) for dy in (-0.08, 0.0, 0.08) for dx in (-0.08, 0.0, 0.08)]
    scales = (1.0,) if n_starts <= 9 else (1.0, 0.9, 1.1)
    offsets = [(dx, dy, s) for s in scales for dx, dy in grid]
    offsets.sort(key=lambda o: (o != (0.0, 0.0, 1.0)))
    return offsets[:n_starts]


def fit(model, image, box=None, initial_shape=None, method="poic", criteria=None, prior=True,
        n_shape=None, n_appearance=None, n_starts=1, keep_history=True):
    """Fit `model` to `image` by inverse-compositional alignment, coarse to fine.

    See :meth:`aam.AAM.fit` for the parameters.
    """
    t_start = time.perf_counter()
    if method not in ALGORITHMS:
        raise ValueError(f"method: unknown {method!r}; choose one of {', '.join(ALGORITHMS)}")
    max_iter, eps = parse_criteria(criteria)
    gray = as_gray(image)
    if initial_shape is not None:
        start = as_points(initial_shape, n_points=model.n_points, name="initial_shape")
    elif box is not None:
        start = model.shape_from_box(box)
    else:
        raise ValueError("fit: give a box=(x, y, w, h) or an initial_shape")
    algos = model.fitting_algorithms(method, prior=prior, n_shape=n_shape, n_appearance=n_appearance)

    shape = start.copy()
    history = [start.copy()] if keep_history else []
    costs, n_iter = [], []
    status = "max_iter"
    c = np.zeros(algos[0].d.n_shape)
    state = None
    for i, (lv, algo) in enumerate(zip(model.levels, algos)):
        d = algo.d
        feat, offset, f = _level_view(gray, shape, lv.reference_scale, d.mean, model.features)
        to_image = (lambda p, f=f, offset=offset: (p + 0.5) / f - 0.5 + offset) if keep_history else None
        s0 = (shape - offset + 0.5) * f - 0.5
        if i == 0 and n_starts > 1:
            size = float(np.mean(s0.max(axis=0) - s0.min(axis=0)))
            centre = s0.mean(axis=0)
            best = None
            for dx, dy, k in start_offsets(n_starts):
                trial = (s0 - centre) * k + centre + np.array([dx, dy]) * size
                out = _level_fit(algo, feat, trial, c, max_iter, eps, lv.reference_scale, to_image)
                score = _residual(algo, feat, out[0], out[3])[0] if out[5] != "diverged" else np.inf
                if best is None or score < best[0]:
                    best = (score, out)
            out = best[1]
        else:
            out = _level_fit(algo, feat, s0, c, max_iter, eps, lv.reference_scale, to_image)
        s, c, pose, state, it, level_status, level_costs, level_history = out
        costs += level_costs
        history += level_history
        n_iter.append(it)
        shape = (s + 0.5) / f - 0.5 + offset
        status = level_status
        if level_status == "diverged":
            break

    # plausibility: texture residual after the best appearance at the finest level
    lv, algo = model.levels[-1], algos[-1]
    feat, offset, f = _level_view(gray, shape, lv.reference_scale, algo.d.mean, model.features)
    residual, b = _residual(algo, feat, (shape - offset + 0.5) * f - 0.5,
                            state if len(n_iter) == len(model.levels) else None)
    c_full, pose_full = model.shape_model.project(shape)
    return FitResult(
        points=shape,
        initial_points=start,
        history=history,
        costs=np.array(costs),
        params={"shape": c_full, "appearance": b / algo.d.tau, "pose": pose_full},
        n_iter=n_iter,
        converged=status == "converged",
        status=status,
        time_ms=1e3 * (time.perf_counter() - t_start),
        mahalanobis=float(np.sqrt(np.sum(c_full ** 2))),
        residual=residual,
        method=method,
    )
