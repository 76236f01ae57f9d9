"""A single-start project-out fit, every level, in one compiled call.

Project-out (Matthews & Baker 2004) is the fast rule: template, Hessian and
update matrix are fixed, so an iteration is one warp, one residual and one
matrix-vector product -- a few microseconds, in which numpy's call
overheads would dominate. For one start (the default of ``method="poic"``
after the start regression, and every frame of a track), the whole fit --
each level's view, the start regression, the iterations and their
bookkeeping -- runs here as one compiled call (:func:`fit_project_out`).

Why two implementations: the general loop (:func:`aam.fitting.fitter.fit_levels`,
with :class:`~aam.fitting.hypotheses.Hypotheses`) runs any update rule on a
batch of starts and prunes them; this one runs one rule on one start,
several times faster. Both use the same update (the rule's precomputed
matrices) and the same compiled step bookkeeping
(:func:`~aam.fitting.hypotheses.advance_hypotheses`);
``tests/test_kernels.py::test_compiled_project_out_takes_the_python_path``
checks that they take the same path.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..start_regression import RegressionForm
from .algorithms import StepGeometry
from .hypotheses import STATUS_NAMES, StepLimits, step_limits
from .project_out_loops import fit_project_out, project_out_level
from .views import VIEW_PAD

__all__ = ["ProjectOutLevel", "ProjectOutOutputs", "project_out_levels", "fit_single_start", "fit_project_out",
           "project_out_level"]


class ProjectOutLevel(NamedTuple):
    """One level of a project-out fit, as :func:`fit_project_out` reads it."""

    ref_scale: float          # the scale of the level's frame
    vertices: np.ndarray      # (P, 3) int64: each frame pixel's triangle corners
    weights: np.ndarray       # (P, 3) float64: and its barycentric weights
    template: np.ndarray      # (D,) float32: the mean texture
    update: np.ndarray        # (n_p + m, D) float32: the update matrix, then the appearance modes
    pull: np.ndarray          # (n_p, n) float64: the prior's pull towards c = 0
    geometry: StepGeometry
    limits: StepLimits


class ProjectOutOutputs(NamedTuple):
    """What :func:`fit_project_out` writes, shapes in the region's pixels."""

    shape: np.ndarray         # (N, 2) where the fit ended
    regressed: np.ndarray     # (N, 2) the start after the start regression
    c: np.ndarray             # (n,) the finest level's coordinates
    n_iter: np.ndarray        # (L,) int64
    status: np.ndarray        # (L,) int64 (STATUS_NAMES)
    costs: np.ndarray         # (L, max_iter)
    trails: np.ndarray        # (L, max_iter, N, 2): each level's shape after every step that moved it
    n_trail: np.ndarray       # (L,) int64: rows of each level's trail
    cost: np.ndarray          # (1,) the final cost
    appearance: np.ndarray    # (m,) float32: the finest level's appearance coordinates


def project_out_levels(algos, ref_scales, eps: float) -> tuple[ProjectOutLevel, ...]:
    """The levels of a project-out fit as :func:`fit_project_out` reads them.

    Parameters
    ----------
    algos : sequence of aam.fitting.algorithms.ProjectOut
        The rule of each level, coarse to fine.
    ref_scales : sequence of float
        Each level's frame scale.
    eps : float
        The convergence threshold (:func:`aam.fitting.criteria.parse_criteria`).
    """
    return tuple(ProjectOutLevel(float(scale), a.d.warp.pixel_vertices, a.d.warp.barycentric, a.d.template,
                                 a.update_and_appearance, a.pull, a.d.geometry, step_limits(eps, a.d.ref_scale))
                 for scale, a in zip(ref_scales, algos))


def fit_single_start(levels: tuple[ProjectOutLevel, ...], regression: RegressionForm, mean: np.ndarray,
                     features: str, gray: np.ndarray, origin: np.ndarray, block: int, start: np.ndarray,
                     max_iter: int, keep_history: bool):
    """A project-out fit of one start, coarse to fine (:func:`fit_project_out`), in image coordinates.

    Parameters
    ----------
    levels : tuple of ProjectOutLevel
        Coarse to fine (:func:`project_out_levels`).
    regression : RegressionForm
        The start regression on the coarsest level (no stages: none).
    mean : (N, 2) ndarray
        The shape model's mean.
    features : str
    gray, origin, block
        The fit's region (:func:`aam.fitting.views.fit_region`).
    start : (N, 2) ndarray
        In image coordinates.
    max_iter : int
        Per level, as :func:`aam.fitting.criteria.parse_criteria` gives it.
    keep_history : bool

    Returns
    -------
    shape, history, costs, n_iter, status, c, settled
        As :func:`aam.fitting.fitter.fit_levels` returns them.
    """
    n_levels, n, finest = len(levels), len(mean), levels[-1]
    outputs = ProjectOutOutputs(np.empty((n, 2)), np.empty((n, 2)), np.zeros(finest.geometry.scaled_modes.shape[0]),
                                np.zeros(n_levels, np.int64), np.zeros(n_levels, np.int64),
                                np.zeros((n_levels, max_iter)), np.empty((n_levels, max(max_iter, 1), n, 2)),
                                np.zeros(n_levels, np.int64), np.empty(1),
                                np.empty(finest.update.shape[0] - finest.pull.shape[0], np.float32))
    local = (start - origin + 0.5) / block - 0.5
    n_run = fit_project_out(gray, local, mean, (VIEW_PAD, 8.0 / block), features == "igo", levels, regression,
                            max_iter, outputs)
    o = outputs

    def to_image(p):
        return (p + 0.5) * block - 0.5 + origin

    history = []
    if keep_history:
        history = [start.copy()] + ([to_image(o.regressed)] if len(regression.stages) else [])
        for level in range(n_run):
            history += [to_image(p) for p in o.trails[level, :o.n_trail[level]]]
    costs = [v for level in range(n_run) for v in o.costs[level, :o.n_iter[level]]]
    status_name = STATUS_NAMES[o.status[n_run - 1]]
    settled = (o.cost, o.appearance[None].astype(np.float64)) if n_run == n_levels else None
    return to_image(o.shape), history, costs, [int(k) for k in o.n_iter[:n_run]], status_name, o.c[None], settled
