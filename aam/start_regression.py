"""A learned start: a short cascade of linear regressions from texture to landmarks.

Cootes, Edwards & Taylor (1998) searched with an AAM by a linear map, learnt
from displaced training examples, from the texture sampled at the current
shape to the correction of that shape. Applied as a cascade, each stage learnt
on what the previous stages leave (as in Xiong & De la Torre's supervised
descent, 2013), a few such maps bring a start from a face box into the
capture range of the inverse-compositional fit for the cost of a few texture
samples, where a search over many starts would otherwise be needed.

Each stage works on the model's coarsest level: the texture is sampled at the
current shape, normalised like the fitter's, less the mean texture; the stage
predicts the displacement of the landmarks in the shape model's own frame
(the current shape's pose divided out), so the map does not depend on where,
how large or how turned the face is. After each stage the shape is projected
onto the first shape modes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .errors import ModelFileError, ParameterError
from .geometry import apply_similarities, invert_similarities
from .shape_model import similarity_basis
from .start_regression_loops import regress_start, stage_features
from .threads import map_on_threads
from .validation import as_count, as_number

__all__ = ["StartRegressor", "RegressionForm", "regress_start", "stage_features", "MAX_STAGES", "MAX_SAMPLES"]

#: Displaced starts per training image, at the most (the defaults use 20): past it, a typo, not a plan.
MAX_SAMPLES = 10_000

#: Starts whose features :meth:`StartRegressor.train` holds at once (5 MB on the default coarse level),
#: their sums added into the normal equations one batch at a time, here: on LFPW's 16,100 starts
#: 1024 gave the regression 5.9-6.5 s on one thread and 3.8-4.0 s on two, against 6.7-7.1 and 4.0-4.4 s at 512.
BATCH = 1024

#: Stages of a cascade (training and a model file): each is a pass over every displaced start, and
#: the defaults use 3; past this many, a typo, not a plan.
MAX_STAGES = 100


class RegressionForm(NamedTuple):
    """A start regression as the compiled loops apply it (:meth:`StartRegressor.compiled_form`)."""

    stages: np.ndarray      # (S, D + 1, r) float32: each stage's map on the kept directions, bias last
    basis: np.ndarray       # (2N, r) float64: the kept displacement directions
    geometry: tuple         # (mean_flat, scaled_modes, unscaled_modes) of the level's shape modes


class StartRegressor:
    """A cascade of linear maps from coarse-level texture to landmark correction.

    Parameters
    ----------
    stages : list of (D + 1, 2N) ndarray
        One map per stage; the last row is the bias.
    n_shape : int
        Shape modes the shape is projected onto after each stage.
    """

    def __init__(self, stages, n_shape: int):
        if not isinstance(stages, (list, tuple)):
            raise ParameterError(f"stages: expected a list of (D + 1, 2N) maps, got {type(stages).__name__}")
        if len(stages) > MAX_STAGES:
            raise ParameterError(f"stages: at most {MAX_STAGES} (aam.start_regression.MAX_STAGES), got {len(stages)}")
        self.n_shape = as_count(n_shape, "n_shape")
        try:
            self.stages = [np.ascontiguousarray(R, dtype=np.float32) for R in stages]
        except (TypeError, ValueError):
            raise ParameterError("stages: expected numeric (D + 1, 2N) maps") from None
        for k, R in enumerate(self.stages):
            if R.ndim != 2 or R.shape != self.stages[0].shape or R.shape[1] % 2 or R.shape[0] < 2:
                raise ParameterError(f"stages: stage {k} has shape {R.shape}; expected (D + 1, 2N) as every stage")
            if not np.all(np.isfinite(R)):
                raise ParameterError(f"stages: stage {k} has non-finite values")

    def check(self, n_features: int, n_points: int, n_shape_modes: int) -> None:
        """Check the cascade fits a model: stages of ``(n_features + 1, 2 n_points)``, at most
        `n_shape_modes` shape modes.

        Raises
        ------
        ParameterError
            Naming what does not match.
        """
        if self.n_shape > n_shape_modes:
            raise ParameterError(f"start regression: uses {self.n_shape} shape modes; the model has {n_shape_modes}")
        for k, R in enumerate(self.stages):
            if R.shape != (n_features + 1, 2 * n_points):
                raise ParameterError(f"start regression: stage {k} has shape {R.shape}; expected "
                                     f"({n_features + 1}, {2 * n_points})")

    @property
    def n_stages(self) -> int:
        """Number of stages of the cascade."""
        return len(self.stages)

    @classmethod
    def train(cls, data, views, starts, truths, n_stages: int = 3, ridge: float = 1.0, progress=None, *,
              make=None, threads: int = 1) -> StartRegressor:
        """Learn the cascade from displaced starts on training images.

        Each stage is one pass over the starts, :data:`BATCH` at a time: the previous stage moves them
        (as :meth:`refine` will), the features where they arrive are added into the normal equations,
        and the stage is their solution. Nothing of size S is held but the starts' coordinates.

        Parameters
        ----------
        data : aam.fitting.algorithms.LevelData
            The coarsest level (frame, mean texture, shape projection).
        views : sequence or re-iterable
            The feature image each start is fitted on (as the fitter crops it), or what `make` makes
            it of; read once a stage.
        starts, truths : (S, N, 2) array_like, or sequences of S (N, 2) arrays
            Each start and its ground truth, in the coordinates of its view; `truths` read once a stage,
            :data:`BATCH` at a time (sliced when they can be, else iterated).
        n_stages : int
        ridge : float
            Ridge penalty, relative to the mean squared feature times the
            number of samples.
        progress : callable, optional
            Called with the number of samples done after each batch's features.
        make : callable, optional
            ``make(items)``: the views of a batch's list of items of `views` (by default the items are
            the views).
        threads : int
            Threads of this process the batches are worked on (:func:`aam.threads.map_on_threads`):
            each batch's views, features and sums made on one, the sums added in the batches' order,
            so the cascade is the same, array for array, whatever the number.
        """
        n = len(starts)
        if not (len(truths) == n and n > 0):
            raise ParameterError(f"starts, truths: expected as many of each (and some), got {n} and {len(truths)}")
        c, pose = np.zeros((n, data.n_shape)), np.zeros((n, 4))
        for a, block in _batches(starts, n):
            c[a:a + len(block)], pose[a:a + len(block)] = data.project_shape(block, c[a:a + len(block)])

        def terms_of_stage(form):
            def batch_terms(batch):
                a, items, batch_truths = batch
                b = a + len(items)
                x = np.empty((b - a, data.template.size + 1), np.float32)
                stage_features(items if make is None else make(items), data.warp.pixel_vertices,
                               data.warp.barycentric, data.template, form.stages, form.basis, form.geometry, c[a:b],
                               pose[a:b], x)
                return b - a, _row_sums(data, x, c[a:b], pose[a:b], batch_truths)

            batches = ((a, items, batch_truths) for (a, items), (_, batch_truths)
                       in zip(_batches(views, n, as_arrays=False), _batches(truths, n)))
            return map_on_threads(batch_terms, batches, threads)

        return cls._cascade(data, n_stages, ridge, terms_of_stage, progress)

    @classmethod
    def train_on_rows(cls, data, c: np.ndarray, pose: np.ndarray, rows_of_stage, truths, n_stages: int = 3,
                      ridge: float = 1.0, progress=None) -> StartRegressor:
        """:meth:`train`, the starts' features made by `rows_of_stage` (on a pool, say).

        Parameters
        ----------
        data : aam.fitting.algorithms.LevelData
        c, pose : (S, n), (S, 4) float64
            The starts' coordinates, updated in place by `rows_of_stage`.
        rows_of_stage : callable
            ``rows_of_stage(form, c, pose)`` yields, in the starts' order, blocks (of any sizes) of
            :func:`stage_features` rows: each start moved by the :class:`RegressionForm` `form`,
            `c` and `pose` updated, then its features. They are summed :data:`BATCH` at a time whatever
            the blocks, so the cascade is the same, array for array, from any source of the same rows
            (and as :meth:`train`'s).
        truths : re-iterable of S (N, 2) arrays
            Each start's truth in its view's coordinates, read once a stage after that start's row.
        n_stages, ridge, progress
            As :meth:`train`.
        """
        n = len(c)
        rows = np.empty((min(n, BATCH), data.template.size + 1), np.float32)

        def terms_of_stage(form):
            truth_blocks, a, filled = _batches(truths, n), 0, 0
            for block in rows_of_stage(form, c, pose):
                yield len(block), None
                while len(block):
                    take = min(len(rows) - filled, len(block))
                    rows[filled:filled + take], block, filled = block[:take], block[take:], filled + take
                    if filled == len(rows) or a + filled == n:
                        yield 0, _row_sums(data, rows[:filled], c[a:a + filled], pose[a:a + filled],
                                           next(truth_blocks)[1])
                        a, filled = a + filled, 0
            if a != n:
                raise ParameterError(f"rows_of_stage: rows of {a} starts, {n} expected")

        return cls._cascade(data, n_stages, ridge, terms_of_stage, progress)

    @classmethod
    def _cascade(cls, data, n_stages, ridge, terms_of_stage, progress) -> StartRegressor:
        """The cascade whose every stage solves the normal equations of the terms ``terms_of_stage(form)``
        yields, in order, as ``(starts done, terms or None)``: `form` the stages so far
        (:meth:`train` and :meth:`train_on_rows`)."""
        n_stages = as_count(n_stages, "n_stages", 1, MAX_STAGES, "aam.start_regression.MAX_STAGES")
        ridge = as_number(ridge, "ridge", 0.0)
        stages = []
        for _ in range(n_stages):
            form = cls(stages[-1:], data.n_shape).compiled_form(data) if stages else cls.no_regression(data)
            sums = _no_sums(data)
            for done, terms in terms_of_stage(form):
                if terms is not None:
                    _add(sums, terms)
                if done and progress is not None:
                    progress(done)
            stages.append(_solved(sums, ridge))
        return cls(stages, data.n_shape)

    def refine(self, data, view: np.ndarray, shape: np.ndarray, form: RegressionForm | None = None) -> np.ndarray:
        """The start `shape` (in `view`'s coordinates) after every stage.

        Parameters
        ----------
        data : aam.fitting.algorithms.LevelData
            The coarsest level with :attr:`n_shape` shape modes.
        view : ndarray
            The feature image of that level.
        shape : (N, 2) ndarray
        form : RegressionForm, optional
            ``compiled_form(data)``, when the caller keeps it.
        """
        stages, basis, geometry = self.compiled_form(data) if form is None else form
        c, pose = data.project_shape(shape[None], np.zeros((1, data.n_shape)))
        view = view if view.ndim == 3 else view[:, :, None]
        regress_start(np.ascontiguousarray(view, dtype=np.float32), data.warp.pixel_vertices,
                      data.warp.barycentric, data.template, stages, basis, geometry, c, pose)
        return data.shape_of(c, pose)[0]

    def compiled_form(self, data) -> RegressionForm:
        """The cascade as :func:`regress_start` applies it on the level `data`: each stage's map
        reduced to the displacement directions a stage's projection keeps (:func:`_kept_directions`)."""
        basis = _kept_directions(data)
        stages = np.ascontiguousarray(np.stack([R @ basis for R in self.stages]), dtype=np.float32)
        return RegressionForm(stages, basis, (data.mean_flat, data.scaled_modes, data.unscaled_modes))

    @staticmethod
    def no_regression(data) -> RegressionForm:
        """A :class:`RegressionForm` of no stage (for a fit that does not regress its start)."""
        return RegressionForm(np.zeros((0, data.template.size + 1, 1), np.float32),
                              np.zeros((data.mean_flat.size, 1)),
                              (data.mean_flat, data.scaled_modes, data.unscaled_modes))

    # -- files ------------------------------------------------------------
    def to_arrays(self, prefix: str) -> dict:
        """The cascade's arrays, keyed ``prefix + stage<k>`` (for a model file)."""
        return {f"{prefix}stage{k}": R for k, R in enumerate(self.stages)}

    @classmethod
    def from_arrays(cls, arrays: dict, prefix: str, n_stages: int, n_shape: int, n_features: int, n_points: int,
                    path: str = "model") -> StartRegressor:
        """Read a cascade written by :meth:`to_arrays`, checking every stage's size."""
        n_stages = as_count(n_stages, "start regression: n_stages", 0, MAX_STAGES, "aam.start_regression.MAX_STAGES")
        stages = []
        for k in range(n_stages):
            key = f"{prefix}stage{k}"
            if key not in arrays:
                raise ModelFileError(f"{path}: start regression stage {k} is missing")
            R = arrays[key]
            if R.shape != (n_features + 1, 2 * n_points):
                raise ModelFileError(f"{path}: start regression stage {k} has shape {R.shape}; "
                                     f"expected ({n_features + 1}, {2 * n_points})")
            if not np.all(np.isfinite(R)):
                raise ModelFileError(f"{path}: start regression stage {k} has non-finite values")
            stages.append(R)
        return cls(stages, n_shape)


def _kept_directions(data):
    """Orthonormal ``(2N, r)`` basis of the model-frame displacements a stage's projection keeps
    (to first order): the mean's similarity motions, the shape modes, and the modes turned by
    90 degrees (how an instance other than the mean rotates). A stage's map is applied on it,
    ``r = 4 + 2 n`` columns instead of ``2N``: the same moves in a tenth of the arithmetic."""
    n = data.scaled_modes.shape[0]
    modes = data.scaled_modes.reshape(n, -1, 2)
    turned = np.stack([-modes[..., 1], modes[..., 0]], axis=-1).reshape(n, -1)
    q, _ = np.linalg.qr(np.vstack([similarity_basis(data.mean), data.scaled_modes, turned]).T)
    return np.ascontiguousarray(q)


def _row_sums(data, x, c, pose, truths):
    """A batch of starts' terms of the normal equations, ``[X^T X, X^T Y, sum of squared features]``
    (rows `x`, at `c` under `pose`, their `truths`)."""
    local = _instances(data, c)
    y = (apply_similarities(truths, invert_similarities(pose)) - local).reshape(len(x), -1)
    # float32 products of a batch's rows (half the time of float64's), summed in float64 by _add; the squared
    # features are the Gram matrix's diagonal
    gram = x.T @ x
    return gram, x.T @ y.astype(np.float32), float(np.trace(gram[:-1, :-1], dtype=np.float64))


def _no_sums(data):
    """The normal equations' terms of no start (float64 zeros), which :func:`_add` adds batches into."""
    dim = data.template.size + 1
    return [np.zeros((dim, dim)), np.zeros((dim, data.mean_flat.size)), 0.0]


def _add(sums, batch):
    """Add a batch's terms (:func:`_row_sums`) into `sums`, in place."""
    sums[0] += batch[0]
    sums[1] += batch[1]
    sums[2] += batch[2]


def _solved(sums, ridge):
    """A stage's map from the normal equations' terms (`sums`' Gram matrix changed): the ridge solution
    (ridge x S x the mean squared feature on the diagonal but the bias'), or the least-squares one when
    that is singular."""
    gram, xty, squares = sums
    dim = len(gram)
    gram[np.arange(dim - 1), np.arange(dim - 1)] += ridge * squares / (dim - 1)
    try:
        return np.linalg.solve(gram, xty)
    except np.linalg.LinAlgError:         # ridge 0 on fewer starts than features: the least-squares one
        return np.linalg.lstsq(gram, xty, rcond=None)[0]


def _instances(data, c):
    """Model-frame shapes ``(K, N, 2)`` of coordinates `c`."""
    return (data.mean_flat + c @ data.scaled_modes).reshape(len(c), -1, 2)


def _batches(items, n, as_arrays=True):
    """``(first index, block)`` of consecutive :data:`BATCH` items of `items` (n of them; sliced when it
    can be, else iterated): a float64 ``(B, N, 2)`` array each when `as_arrays`, else a list."""
    sliced = hasattr(items, "__getitem__")           # a sequence, an array: a block at once
    iterator = None if sliced else iter(items)
    for a in range(0, n, BATCH):
        block = items[a:a + BATCH] if sliced else [item for _, item in zip(range(min(BATCH, n - a)), iterator)]
        if len(block) < min(BATCH, n - a):
            raise ParameterError(f"views, starts, truths: {a + len(block)} given, {n} expected")
        yield a, (np.asarray(block, dtype=np.float64) if as_arrays else list(block))

