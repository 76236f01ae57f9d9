"""Figures that show what a trained AAM has learnt and how a fit proceeds.

Each ``*_figure`` function takes a model (and data where it needs some),
writes one PNG with matplotlib's Agg backend (no display needed) and returns
the path. :func:`write_figures` (what ``aam figures`` runs) trains a model on
a dataset folder when none is given and writes them all.

Images are shown in RGB (OpenCV's BGR converted); shapes are drawn in image
orientation (y down).

Examples
--------
>>> import os, tempfile
>>> with tempfile.TemporaryDirectory() as folder:
...     paths = write_figures(folder, data_dir="data/synthetic")
...     [os.path.basename(p) for p in paths]
['modes.png', 'shape_space.png', 'basis.png', 'fit.png', 'morph.png', 'edit.png']
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import ArrayLike

from .drawing import draw_landmarks, to_bgr8
from .errors import ParameterError, ParameterTypeError
from .evaluation import normalised_error, perturbed_box
from .fitting.result import FitResult
from .landmarks import load_dataset
from .model import AAM
from .plots import pyplot
from .shape_model import ShapeModel
from .space.figures import edit_figure, morph_figure
from .validation import as_points

__all__ = [
    "write_figures",
    "modes_figure",
    "shape_space_figure",
    "basis_figure",
    "fit_figure",
    "mode_sweep",
    "shape_coordinates",
    "error_history",
]

DPI = 110
_START, _FINAL, _TRUTH = "#f2c200", "#22b14c", "#e03030"
_TRAIN, _TEST = "#1f77b4", "#ff7f0e"


def _rgb(image):
    """An RGB uint8 copy of a gray / BGR image (uint8 or float) for imshow."""
    return cv2.cvtColor(to_bgr8(image), cv2.COLOR_BGR2RGB)


def _plot_shape(ax, points, contours, color, lw=1.2, ms=2.5, alpha=1.0, label=None, zorder=2):
    """Draw contours (lines) and points of one shape on a matplotlib axes."""
    pts = np.asarray(points, dtype=np.float64)
    drawn = np.zeros(len(pts), bool)
    for idx, closed in contours or []:
        idx = list(idx) + ([idx[0]] if closed else [])
        ax.plot(pts[idx, 0], pts[idx, 1], "-", color=color, lw=lw, alpha=alpha, zorder=zorder)
        drawn[list(idx)] = True
    if ms > 0 or not drawn.any():
        ax.plot(pts[:, 0], pts[:, 1], "o", color=color, ms=max(ms, 1.5), alpha=alpha, lw=0,
                label=label, zorder=zorder + 0.1)
    elif label is not None:
        ax.plot([], [], "-", color=color, lw=lw, label=label)


def _save(fig, path):
    """Write `fig` to `path` as a PNG and close it; returns the path as a str."""
    path = os.fspath(path)
    fig.savefig(path, dpi=DPI)
    pyplot().close(fig)
    return path


# -- helpers computing what the figures show ----------------------------------
def mode_sweep(shape_model: ShapeModel, mode: int, sigmas: Sequence[float] = (-2.0, 0.0, 2.0)) -> np.ndarray:
    """Shapes of the model with one coordinate swept, the others at zero.

    Parameters
    ----------
    shape_model : ShapeModel
    mode : int
        0-based index of the swept mode.
    sigmas : sequence of float
        Values of coordinate `mode`, in standard deviations.

    Returns
    -------
    (len(sigmas), N, 2) ndarray
        The instances, in the model's normalised frame.

    Raises
    ------
    ParameterError
        When the model has no mode `mode`.

    Examples
    --------
    >>> data = aam.load_dataset("data/synthetic/train")
    >>> shape_model = aam.ShapeModel.train(data.shapes)
    >>> shapes = mode_sweep(shape_model, 0)
    >>> shapes.shape, bool(np.allclose(shapes[1], shape_model.mean))     # the middle one is the mean
    ((3, 68, 2), True)
    """
    try:
        index = int(mode)
    except (TypeError, ValueError):
        raise ParameterTypeError(f"mode: expected an integer, got {mode!r}") from None
    if not 0 <= index < shape_model.n_modes:
        raise ParameterError(f"mode: must be in [0, {shape_model.n_modes}), got {mode}")
    out = []
    for s in sigmas:
        c = np.zeros(shape_model.n_modes)
        c[index] = float(s)
        out.append(shape_model.instance(c))
    return np.array(out)


def shape_coordinates(shape_model: ShapeModel, shapes: Sequence[ArrayLike]) -> np.ndarray:
    """Shape coordinates ``c`` (sigma units) of each shape: ``(M, K)``, via ``project``.

    Examples
    --------
    >>> data = aam.load_dataset("data/synthetic/train")
    >>> shape_model = aam.ShapeModel.train(data.shapes)
    >>> c = shape_coordinates(shape_model, data.shapes)
    >>> c.shape == (len(data.shapes), shape_model.n_modes)
    True
    >>> bool(np.allclose(c.mean(axis=0), 0, atol=0.01))          # the training set is centred
    True
    """
    return np.array([shape_model.project(s)[0] for s in shapes]).reshape(len(shapes), shape_model.n_modes)


def error_history(result: FitResult, ground_truth: ArrayLike) -> np.ndarray:
    """Normalised point error of every shape in ``result.history`` (the start first).

    Examples
    --------
    >>> data = aam.load_dataset("data/synthetic/train")
    >>> model = aam.AAM.train(data.images[:20], data.shapes[:20], detector=False,
    ...                       start_regression={"n_samples": 2})
    >>> image, truth = data[0]
    >>> result = model.fit(image, box=aam.evaluation.bounding_box(truth))
    >>> errors = error_history(result, truth)
    >>> len(errors) == len(result.history), bool(errors[-1] == result.error(truth))
    (True, True)
    """
    return np.array([normalised_error(h, ground_truth) for h in result.history])


# -- the figures ---------------------------------------------------------------
def modes_figure(model: AAM | ShapeModel, path: str | os.PathLike, *, n_modes: int = 3,
                 sigma: float = 2.0) -> str:
    """Grid of the mean shape with the first shape modes at -2σ, 0, +2σ.

    Parameters
    ----------
    model : AAM or ShapeModel
    path : str or Path
        Where to write the PNG.
    n_modes : int
        Rows: the first `n_modes` modes (fewer if the model has fewer).
    sigma : float
        Sweep extent, in standard deviations.

    Returns
    -------
    str
        `path`.

    Examples
    --------
    >>> import os, tempfile
    >>> shape_model = aam.ShapeModel.train(aam.load_dataset("data/synthetic/train").shapes)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = modes_figure(shape_model, os.path.join(folder, "modes.png"), n_modes=2)
    ...     os.path.getsize(path) > 10_000
    True
    """
    plt = pyplot()
    sm = getattr(model, "shape_model", model)
    k = max(1, min(int(n_modes), sm.n_modes))
    values = (-sigma, 0.0, sigma)
    sweeps = [mode_sweep(sm, m, values) for m in range(k)]
    allpts = np.concatenate([s.reshape(-1, 2) for s in sweeps])
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    pad = 0.06 * (hi - lo).max()
    fig, axes = plt.subplots(k, 3, figsize=(7.2, 2.45 * k + 0.5), squeeze=False)
    for m, shapes in enumerate(sweeps):
        for j, (v, shape) in enumerate(zip(values, shapes)):
            ax = axes[m, j]
            if v != 0:
                _plot_shape(ax, sm.mean, sm.contours, "0.75", lw=0.9, ms=0)
            _plot_shape(ax, shape, sm.contours, "#1f4e9c" if v == 0 else ("#c0392b" if v > 0 else "#138d75"),
                        lw=1.4, ms=2.2)
            ax.set_xlim(lo[0] - pad, hi[0] + pad)
            ax.set_ylim(hi[1] + pad, lo[1] - pad)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            label = "mean" if v == 0 else f"$c_{m + 1} = {v:+g}\\sigma$"
            ax.set_title(label, fontsize=9)
        axes[m, 0].set_ylabel(f"mode {m + 1}\n{100 * sm.explained_variance_ratio[m]:.1f}% of variance",
                              fontsize=9)
    fig.suptitle(f"Shape modes (grey: mean shape; {sm.n_modes} modes, "
                 f"{100 * np.sum(sm.explained_variance_ratio):.0f}% of variance kept)", fontsize=10)
    fig.tight_layout()
    return _save(fig, path)


def shape_space_figure(model: AAM | ShapeModel, train_shapes: Sequence[ArrayLike], path: str | os.PathLike, *,
                       test_shapes: Sequence[ArrayLike] | None = None,
                       train_images: Sequence[np.ndarray] | None = None, n_thumbnails: int = 6) -> str:
    """Training (and test) faces as points in the plane of shape coordinates (c1, c2).

    Parameters
    ----------
    model : AAM or ShapeModel
    train_shapes : sequence of (N, 2) array_like
    path : str or Path
    test_shapes : sequence of (N, 2) array_like, optional
        Drawn in another colour.
    train_images : sequence of ndarray, optional
        When given, the most extreme training faces are shown as thumbnails
        (pose removed) next to their points; otherwise as shape glyphs.
    n_thumbnails : int

    Returns
    -------
    str
        `path`.

    Raises
    ------
    ParameterError
        When the model has fewer than 2 shape modes.

    Examples
    --------
    >>> import os, tempfile
    >>> train, test = aam.load_dataset("data/synthetic/train"), aam.load_dataset("data/synthetic/test")
    >>> shape_model = aam.ShapeModel.train(train.shapes, contours=train.contours)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = shape_space_figure(shape_model, train.shapes, os.path.join(folder, "space.png"),
    ...                               test_shapes=test.shapes)
    ...     os.path.getsize(path) > 10_000
    True
    """
    from matplotlib.offsetbox import AnnotationBbox, OffsetImage  # noqa: PLC0415 -- import cost (aam.plots.pyplot)

    plt = pyplot()
    sm = getattr(model, "shape_model", model)
    if sm.n_modes < 2:
        raise ParameterError("model: the shape space figure needs at least 2 shape modes")
    c_train = shape_coordinates(sm, train_shapes)
    c_test = shape_coordinates(sm, test_shapes) if test_shapes is not None and len(test_shapes) else None
    evr = sm.explained_variance_ratio
    fig, ax = plt.subplots(figsize=(7.0, 6.4))
    theta = np.linspace(0, 2 * np.pi, 200)
    for r, ls in ((2, "--"), (3, ":")):
        ax.plot(r * np.cos(theta), r * np.sin(theta), ls, color="0.45", lw=1, zorder=1)
        ax.text(r * np.cos(np.pi / 4) + 0.08, r * np.sin(np.pi / 4) + 0.08, f"{r}σ", color="0.35", fontsize=8)
    ax.axhline(0, color="0.85", lw=0.8, zorder=0)
    ax.axvline(0, color="0.85", lw=0.8, zorder=0)
    ax.scatter(c_train[:, 0], c_train[:, 1], s=22, color=_TRAIN, edgecolor="white", lw=0.5, zorder=3,
               label=f"training faces ({len(c_train)})")
    if c_test is not None:
        ax.scatter(c_test[:, 0], c_test[:, 1], s=30, color=_TEST, marker="^", edgecolor="white", lw=0.5,
                   zorder=3, label=f"test faces ({len(c_test)})")

    # thumbnails (or glyphs) of the faces farthest out in a few directions
    pick = []
    if n_thumbnails > 0:
        angles = np.arctan2(c_train[:, 1], c_train[:, 0])
        radius = np.hypot(c_train[:, 0], c_train[:, 1])
        for a in np.linspace(-np.pi, np.pi, n_thumbnails, endpoint=False) + np.pi / n_thumbnails:
            gap = np.abs(np.angle(np.exp(1j * (angles - a))))
            score = np.where(gap < np.pi / n_thumbnails, radius, -np.inf)
            i = int(np.argmax(score))
            if np.isfinite(score[i]) and i not in pick:
                pick.append(i)
    extent = max(3.3, np.abs(c_train[:, :2]).max() * 1.05,
                 np.abs(c_test[:, :2]).max() * 1.05 if c_test is not None else 0)
    lim = extent + 1.6 if pick else extent + 0.3
    for i in pick:
        x, y = c_train[i, :2]
        direction = np.array([x, y]) / max(np.hypot(x, y), 1e-9)
        place = np.array([x, y]) + direction * 1.1
        place = np.clip(place, -lim + 0.8, lim - 0.8)
        if train_images is not None:
            thumb = _thumbnail(train_images[i], train_shapes[i], 56, sm)
            box = OffsetImage(thumb, zoom=1.0)
        else:
            box = OffsetImage(_glyph(sm.instance(c_train[i]), sm.contours, 56), zoom=1.0)
        ab = AnnotationBbox(box, (x, y), xybox=tuple(place), xycoords="data", boxcoords="data",
                            frameon=True, pad=0.15, bboxprops=dict(edgecolor=_TRAIN, lw=1),
                            arrowprops=dict(arrowstyle="-", color=_TRAIN, lw=0.8), zorder=4)
        ax.add_artist(ab)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel(f"$c_1$ (σ units; mode 1, {100 * evr[0]:.1f}% of variance)")
    ax.set_ylabel(f"$c_2$ (σ units; mode 2, {100 * evr[1]:.1f}% of variance)")
    ax.set_title("Faces in shape space: coordinates from ShapeModel.project", fontsize=10)
    ax.legend(loc="lower left", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    return _save(fig, path)


def _thumbnail(image, points, size, shape_model):
    """Square RGB crop of `image` around its face, `size` pixels wide, with
    the face's pose (from ``shape_model.project``) undone: shape differences only."""
    _, (a, b, tx, ty) = shape_model.project(points)
    mean = shape_model.mean
    lo, hi = mean.min(axis=0), mean.max(axis=0)
    k = 1.2 * max(hi - lo) / size                       # model units per thumbnail pixel
    corner = (lo + hi) / 2 - k * (size - 1) / 2          # model coordinates of pixel (0, 0)
    rot = np.array([[a, -b], [b, a]])
    m = np.hstack([rot * k, (rot @ corner + [tx, ty])[:, None]])
    return cv2.warpAffine(_rgb(image), m, (size, size), flags=cv2.INTER_AREA | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=(255, 255, 255))


def _glyph(shape, contours, size):
    """A small white RGB image with `shape` drawn on it."""
    lo, hi = shape.min(axis=0), shape.max(axis=0)
    scale = 0.85 * size / max(hi - lo)
    pts = (shape - (lo + hi) / 2) * scale + (size - 1) / 2
    img = np.full((size, size, 3), 255, np.uint8)
    draw_landmarks(img, pts, contours, color=(150, 80, 30), radius=1)
    return _rgb(img)


def _frame_image(warp, texture, fill=np.nan):
    """A texture vector drawn on the warp's reference frame (`fill` outside the face)."""
    return warp.to_frame(np.asarray(texture, dtype=np.float64), fill=fill)


def basis_figure(model: AAM, path: str | os.PathLike, *, n_columns: int = 5, sigma: float = 2.0) -> str:
    """Shape basis, appearance (texture) basis and combined model instances.

    Row 1: instances along shape mode 1 with the mean texture. Row 2: the
    mean texture and the first texture modes on the reference frame
    (diverging colours). Row 3: combined appearance instances along its
    first two modes: ``a -> (c, b) -> synthesize``, the texture drawn on
    the mean and deformed to the shape.

    Parameters
    ----------
    model : AAM
    path : str or Path
    n_columns : int
        Panels per row (at least 3).
    sigma : float
        Extent of the sweeps, in standard deviations.

    Returns
    -------
    str
        `path`.

    Examples
    --------
    >>> import os, tempfile
    >>> data = aam.load_dataset("data/synthetic/train")
    >>> model = aam.AAM.train(data.images[:20], data.shapes[:20], contours=data.contours, features="intensity",
    ...                       detector=False, start_regression={"n_samples": 2})
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = basis_figure(model, os.path.join(folder, "basis.png"), n_columns=4)
    ...     os.path.getsize(path) > 10_000
    True
    """
    plt = pyplot()
    n_columns = max(3, int(n_columns))
    sm = model.shape_model
    lv = model.levels[-1]
    tex, app, warp = lv.texture, lv.appearance, lv.warp
    fig, axes = plt.subplots(3, n_columns, figsize=(2.0 * n_columns + 0.5, 7.0), squeeze=False)
    pose, size = model.default_pose()

    def show_gray(ax, img, title):
        ax.imshow(np.clip(img, 0, 255), cmap="gray", vmin=0, vmax=255, interpolation="bilinear")
        ax.set_title(title, fontsize=8.5)

    # rows 1 and 3 are rendered first, then cropped alike to the faces
    renders = [[], [], []]
    for v in np.linspace(-sigma, sigma, n_columns):
        img, pts = model.synthesize(c=[v], pose=pose, image_size=size)
        renders[0].append((img, pts, "mean shape" if abs(v) < 1e-9 else f"shape $c_1 = {v:+.3g}\\sigma$"))
    settings = [(0, -sigma), (None, 0.0), (0, sigma)]
    for m in range(1, app.n_modes):
        settings += [(m, -sigma), (m, sigma)]
    for m, v in settings[:n_columns] if app.n_modes else [(None, 0.0)]:
        a = np.zeros(app.n_modes)
        if m is not None:
            a[m] = v
        c, b = app.instance(a)
        img, pts = model.synthesize(c, b, pose=pose, image_size=size)
        renders[2].append((img, pts, "mean appearance" if m is None
                           else f"appearance $a_{m + 1} = {v:+g}\\sigma$"))
    allpts = np.concatenate([r[1] for row in renders for r in row])
    x0, y0 = np.maximum(np.floor(allpts.min(axis=0)).astype(int) - 4, 0)
    x1, y1 = np.minimum(np.ceil(allpts.max(axis=0)).astype(int) + 5, np.array(size))
    mean_pts = sm.instance((), pose) - [x0, y0]
    for r in (0, 2):
        for j, (img, _, title) in enumerate(renders[r]):
            show_gray(axes[r, j], img[y0:y1, x0:x1], title)
            if not title.startswith("mean"):
                _plot_shape(axes[r, j], mean_pts, sm.contours, "#00d0ff", lw=0.7, ms=0, alpha=0.7)
        for j in range(len(renders[r]), n_columns):
            axes[r, j].set_visible(False)

    # row 2: mean texture and texture modes (diverging colours, symmetric scale)
    first = (lambda t: t[..., 0]) if tex.mean.ndim > 1 else (lambda t: t)
    show_gray(axes[1, 0], _frame_image(warp, first(tex.to_intensity(tex.mean)), fill=255), "mean texture")
    cmap = plt.get_cmap("RdBu_r").with_extremes(bad="white")
    n_tex = min(n_columns - 1, tex.n_modes)
    im = None
    for j in range(n_tex):
        mode = first(tex.modes[j])
        lim = np.abs(mode).max() or 1.0
        im = axes[1, j + 1].imshow(_frame_image(warp, mode / lim), cmap=cmap, vmin=-1, vmax=1,
                                   interpolation="bilinear")
        axes[1, j + 1].set_title(f"texture mode {j + 1} ({100 * tex.explained_variance_ratio[j]:.1f}%)",
                                 fontsize=8.5)
    for j in range(n_tex + 1, n_columns):
        axes[1, j].set_visible(False)

    for ax in axes.ravel():
        ax.set_xticks([])
        ax.set_yticks([])
    for r, label in enumerate(["shape basis\n(mean texture)", "texture basis\n(reference frame)",
                               "combined\nappearance"]):
        axes[r, 0].set_ylabel(label, fontsize=9)
    fig.suptitle("Shape basis, texture basis and combined appearance instances (finest level; "
                 "cyan: mean shape)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.94, 1))
    if im is not None:
        box = axes[1, n_columns - 1].get_position()
        cax = fig.add_axes([0.945, box.y0 + 0.1 * box.height, 0.01, 0.8 * box.height])
        cb = fig.colorbar(im, cax=cax, ticks=[-1, 0, 1])
        cb.ax.tick_params(labelsize=7)
        cb.set_label("mode / max|mode|", fontsize=7.5, labelpad=1)
    return _save(fig, path)


def fit_figure(model: AAM, image: np.ndarray, ground_truth: ArrayLike, path: str | os.PathLike, *, seed: int = 0,
               method: str = "aic", n_intermediate: int = 4) -> str:
    """A fit's successive guesses from a perturbed box, its cost and its error per iteration.

    Parameters
    ----------
    model : AAM
    image : ndarray
        The test image (BGR or gray, as OpenCV loads it).
    ground_truth : (N, 2) array_like
        Its true landmarks; the start box is :func:`aam.evaluation.perturbed_box`
        of them with ``numpy.random.default_rng(seed)``.
    path : str or Path
    seed : int
    method : {"aic", "sic", "poic"}
    n_intermediate : int
        Intermediate shapes drawn between start and final.

    Returns
    -------
    str
        `path`.

    Examples
    --------
    >>> import os, tempfile
    >>> data = aam.load_dataset("data/synthetic/train")
    >>> model = aam.AAM.train(data.images[:20], data.shapes[:20], contours=data.contours, features="intensity",
    ...                       detector=False, start_regression={"n_samples": 2})
    >>> image, truth = aam.load_dataset("data/synthetic/test")[0]
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = fit_figure(model, image, truth, os.path.join(folder, "fit.png"), seed=1)
    ...     os.path.getsize(path) > 10_000
    True
    """
    plt = pyplot()
    gt = as_points(ground_truth, n_points=model.n_points, name="ground_truth")
    box = perturbed_box(gt, np.random.default_rng(seed))
    result = model.fit(image, box=box, method=method)
    contours = model.contours
    errors = error_history(result, gt)
    hist = result.history
    n_total = len(hist) - 1
    bounds = np.cumsum(result.n_iter)[:-1]

    fig, axes = plt.subplots(1, 3, figsize=(13.5, 5.2), gridspec_kw=dict(width_ratios=[1.15, 1, 1]),
                             layout="constrained")
    ax = axes[0]
    ax.imshow(_rgb(image))
    every = np.concatenate([np.concatenate(hist), gt])
    lo, hi = every.min(axis=0), every.max(axis=0)
    pad = 0.12 * (hi - lo).max()
    h, w = np.asarray(image).shape[:2]
    ax.set_xlim(max(-0.5, lo[0] - pad), min(w - 0.5, hi[0] + pad))
    ax.set_ylim(min(h - 0.5, hi[1] + pad), max(-0.5, lo[1] - pad))
    bx, by, bw, bh = box
    ax.add_patch(plt.Rectangle((bx, by), bw, bh, fill=False, ec=_START, lw=1, ls="--"))
    _plot_shape(ax, result.initial_points, contours, _START, lw=1.2, ms=2, label="start (perturbed box)")
    if n_total > 1 and n_intermediate > 0:
        picks = np.unique(np.linspace(1, n_total - 1, min(n_intermediate, n_total - 1)).round().astype(int))
        cmap = plt.get_cmap("cool")
        for q, i in enumerate(picks):
            _plot_shape(ax, hist[i], contours, cmap(q / max(1, len(picks) - 1)), lw=0.8, ms=0, alpha=0.8,
                        label=f"iteration {i}")
    _plot_shape(ax, gt, contours, _TRUTH, lw=2.4, ms=0, alpha=0.75, zorder=3)
    ax.plot(gt[:, 0], gt[:, 1], "o", mfc="none", mec=_TRUTH, ms=4.5, mew=1.0, zorder=3.1, label="ground truth")
    _plot_shape(ax, result.points, contours, _FINAL, lw=1.4, ms=2.2, label="final", zorder=4)
    d = result.points - result.initial_points
    ax.quiver(result.initial_points[:, 0], result.initial_points[:, 1], d[:, 0], d[:, 1], angles="xy",
              scale_units="xy", scale=1, color="white", width=0.003, headwidth=4, alpha=0.8, zorder=5)
    ax.set_title("Successive guesses (arrows: start → final)", fontsize=9.5)
    fig.suptitle(f"{method.upper()} fit from a perturbed box (seed {seed}): normalised error "
                 f"{errors[0]:.3f} → {errors[-1]:.3f} in {n_total} iterations {tuple(result.n_iter)}, "
                 f"{result.status}", fontsize=10.5)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=3, fontsize=7.5, frameon=False)
    ax.set_xticks([])
    ax.set_yticks([])

    def level_lines(a):
        for b in bounds:
            a.axvline(b + 0.5, color="0.5", ls="--", lw=0.9)
        starts = np.concatenate([[0], bounds])
        ends = np.concatenate([bounds, [n_total]])
        for k, (s, e) in enumerate(zip(starts, ends)):
            if e > s:
                a.text((s + e) / 2 + 0.5, 1.0, f"level {k + 1}\n×{model.levels[k].scale:g}",
                       transform=a.get_xaxis_transform(), ha="center", va="top", fontsize=7.5, color="0.35")

    ax = axes[1]
    it = np.arange(1, len(result.costs) + 1)
    ax.plot(it, result.costs, "o-", color="#6a3d9a", ms=3.5, lw=1.4)
    if len(result.costs) and np.all(result.costs > 0):
        ax.set_yscale("log")
    level_lines(ax)
    ax.set_xlabel("iteration")
    ax.set_ylabel("RMS texture residual (normalised)")
    ax.set_title("Cost per iteration (result.costs)", fontsize=9.5)
    ax.grid(alpha=0.3)
    ax.set_xlim(0, max(1, n_total) + 1)
    ax.margins(y=0.25)

    ax = axes[2]
    ax.plot(np.arange(len(errors)), errors, "o-", color=_FINAL, ms=3.5, lw=1.4)
    ax.axhline(0.05, color=_TRUTH, lw=0.9, ls=":", label="failure threshold 0.05")
    if np.all(errors > 0):
        ax.set_yscale("log")
    level_lines(ax)
    ax.set_xlabel("iteration (0 = start)")
    ax.set_ylabel("point error / face size")
    ax.set_title("Normalised point error against ground truth", fontsize=9.5)
    ax.grid(alpha=0.3)
    ax.set_xlim(-0.5, max(1, n_total) + 0.5)
    ax.margins(y=0.25)
    ax.legend(loc="lower left", fontsize=7.5)
    return _save(fig, path)


# -- all of them -------------------------------------------------------------------
def _resolve_data_dir(data_dir):
    """`data_dir`, or the same relative path next to the package when only that exists."""
    p = Path(data_dir)
    if not p.exists() and not p.is_absolute():
        alt = Path(__file__).resolve().parents[1] / p
        if alt.exists():
            return alt
    return p


def write_figures(out_dir: str | os.PathLike, *, data_dir: str | os.PathLike = "data/synthetic", seed: int = 0,
                  model: AAM | None = None) -> list[str]:
    """Write the model figures as PNG files into `out_dir`.

    Parameters
    ----------
    out_dir : str or Path
        Created if missing.
    data_dir : str or Path
        Folder with ``train/`` and ``test/`` landmarked images (a relative
        path is also looked up next to the package, for the bundled data).
    seed : int
        Seed of the perturbed start box of the fit figure.
    model : AAM, optional
        Trained on ``data_dir/train`` when omitted, on intensities, so its
        synthesised instances are pictures a person can read.

    Returns
    -------
    list of str
        Paths of ``modes.png``, ``shape_space.png``, ``basis.png``, ``fit.png``, and with two faces
        to fit or more, ``morph.png`` (between the first two) and ``edit.png`` (two sigmas along
        the first shape mode).

    Raises
    ------
    ParameterError
        When `model` is not an intensity model (its textures cannot be drawn).
    DatasetError
        When ``data_dir/train`` is not a landmarked dataset folder.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = _resolve_data_dir(data_dir)
    train = load_dataset(data / "train")
    test = load_dataset(data / "test") if (data / "test").is_dir() else None
    if model is None:
        model = AAM.train(train.images, train.shapes, contours=train.contours, detector=False,
                          features="intensity")
    if model.features != "intensity":
        raise ParameterError(f"figures: need an intensity model to draw textures, got features={model.features!r}")
    paths = [
        modes_figure(model, out / "modes.png"),
        shape_space_figure(model, train.shapes, out / "shape_space.png",
                           test_shapes=test.shapes if test is not None else None, train_images=train.images),
        basis_figure(model, out / "basis.png"),
    ]
    fit_set = test if test is not None and len(test.shapes) else train
    image, points = fit_set[0]
    paths.append(fit_figure(model, image, points, out / "fit.png", seed=seed))
    if len(fit_set.shapes) > 1:                      # moves in the space (aam.space.figures)
        paths.append(morph_figure(model, image, points, *fit_set[1], out / "morph.png"))
        paths.append(edit_figure(model, image, points, out / "edit.png"))
    return paths
