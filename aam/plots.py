"""Plots (matplotlib, written to PNG files without a display).

The output path of a plot is checked before it is drawn
(:func:`aam.outputs.output_file`): one of :data:`PLOT_EXTENSIONS`, not a
folder, in a folder that can be written (missing folders are created).

Examples
--------
>>> plot_ced({"aic": [0.01]}, "ced.xyz")
Traceback (most recent call last):
aam.errors.ParameterError: path ced.xyz: unsupported extension '.xyz' (expected one of .png, ...)
"""

from __future__ import annotations

import os
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike

from .evaluation import ced_curve
from .outputs import output_file

__all__ = ["PLOT_EXTENSIONS", "check_plot_path", "plot_ced", "plot_convergence", "pyplot"]

#: File extensions a plot can be written to (matplotlib's Agg backend; compared lower-case).
PLOT_EXTENSIONS = (".png", ".pdf", ".svg", ".svgz", ".eps", ".ps", ".jpg", ".jpeg", ".tif", ".tiff")


def check_plot_path(path: str | os.PathLike, *, name: str = "path") -> str:
    """Check, before drawing, that a plot can be written to `path`; returns it.

    Raises
    ------
    ParameterError
        Naming `name`: an extension not in :data:`PLOT_EXTENSIONS`, a folder,
        or a folder that cannot be created or written in.
    """
    return output_file(path, name=name, extensions=PLOT_EXTENSIONS)


def pyplot() -> ModuleType:
    """``matplotlib.pyplot`` on the Agg backend (no display needed).

    Imported when a plot is first drawn, not with the package: it takes
    1.8 s here, more than the rest of ``import aam``.
    """
    import matplotlib  # noqa: PLC0415 -- import cost, see the docstring

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    return plt


def plot_ced(errors_by_name: dict[str, ArrayLike], path: str | os.PathLike, *, max_error: float = 0.1,
             title: str = "Cumulative error distribution") -> str | os.PathLike:
    """Write a CED plot of several methods' normalised errors to `path`; returns `path`.

    Parameters
    ----------
    errors_by_name : dict
        Method name -> its normalised errors (one per image), a curve each
        (:func:`aam.evaluation.ced_curve`).
    path : str or path-like
        The file to write (PNG, or another of :data:`PLOT_EXTENSIONS`).
    max_error : float
        Right end of the error axis.
    title : str

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = plot_ced({"start": [0.06, 0.08, 0.04], "aic": [0.01, 0.02, 0.07]},
    ...                     os.path.join(folder, "ced.png"))
    ...     os.path.getsize(path) > 0
    True
    """
    check_plot_path(path)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.2), dpi=110)
    for name, errors in errors_by_name.items():
        t, frac = ced_curve(errors, max_error=max_error)
        e = np.asarray(errors, dtype=float)
        ax.plot(t, frac, lw=2, label=f"{name} (mean {e.mean():.3f})" if e.size else name)
    ax.axvline(0.05, color="0.6", ls="--", lw=1)
    ax.set_xlabel("normalised point error (mean distance / face size)")
    ax.set_ylabel("fraction of images")
    ax.set_xlim(0, max_error)
    ax.set_ylim(0, 1.0)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_convergence(result: dict, path: str | os.PathLike, *,
                     title: str = "Convergence from perturbed starts") -> str | os.PathLike:
    """Plot :func:`aam.evaluation.convergence_experiment` output: fraction converged vs perturbation,
    one panel per threshold; returns `path`.

    Examples
    --------
    >>> import os, tempfile
    >>> result = {"magnitudes": [0.0, 0.2, 0.4], "thresholds": [0.02],
    ...           "converged": {0.02: {"aic": [1.0, 0.8, 0.3], "poic": [1.0, 0.6, 0.1]}}}
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = plot_convergence(result, os.path.join(folder, "convergence.png"))
    ...     os.path.getsize(path) > 0
    True
    """
    check_plot_path(path)
    plt = pyplot()
    thresholds = result["thresholds"]
    fig, axes = plt.subplots(1, len(thresholds), figsize=(5.5 * len(thresholds), 4.2), dpi=110, squeeze=False)
    mags = result["magnitudes"]
    for ax, t in zip(axes[0], thresholds):
        for name, fractions in result["converged"][float(t)].items():
            ax.plot(mags, fractions, marker="o", lw=2, label=name)
        ax.set_xlabel("start perturbation m (shift m face sizes, scale exp(+-m))")
        ax.set_ylabel(f"fraction converged (final error < {t:g})")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
