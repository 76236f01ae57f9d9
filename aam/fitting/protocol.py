"""What every landmark model offers: the protocol the tracker, the Facemark adapter and the CLI rely on.

Two kinds of model implement it: :class:`aam.AAM` (``kind == "AAM"``) and
:class:`aam.ASM` (``kind == "ASM"``). Code that works with "a model" uses
only what is written here; where it must set options only one kind has
(an AAM's update rule, its levels), it asks ``model.kind``, never the
presence of an attribute.

A model is what was learnt; its :meth:`~LandmarkModel.fitter` is how it is
fitted with given settings (precomputed once); a fit returns a
:class:`~aam.fitting.result.FitResult`, the same for both kinds.

Examples
--------
>>> data = aam.load_dataset("data/synthetic/train")
>>> asm = aam.ASM.train(data.images[:10], data.shapes[:10])
>>> isinstance(asm, LandmarkModel), isinstance(asm.fitter(), LandmarkFitter)
(True, True)
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping
from typing import Protocol, runtime_checkable

import numpy as np

from ..boxes import BOX_KINDS, check_relation
from ..detection import DETECTORS
from ..errors import AAMError, ModelFileError, ParameterError, ParameterTypeError
from ..limits import MAX_PRIOR_WEIGHT
from ..validation import as_count, as_number
from .result import FitResult

__all__ = ["LandmarkModel", "LandmarkFitter", "MODEL_KINDS", "check_model_meta", "check_calibration",
           "model_file_errors", "CALIBRATION_KEYS"]

#: The thresholds a calibration entry of ``meta["tracking"]["calibrations"]`` holds (besides its ``config``).
CALIBRATION_KEYS = ("residual", "mahalanobis", "residual_typical")

#: The kinds of landmark model, as ``model.kind`` and the model file name them.
MODEL_KINDS = ("AAM", "ASM")


@runtime_checkable
class LandmarkFitter(Protocol):
    """A model made ready to fit with fixed settings (``model.fitter(**options)``)."""

    def fit(self, image: np.ndarray, *, box=None, initial_shape=None, criteria=None, n_starts: int | None = None,
            regress: bool | None = None, keep_history: bool = True) -> FitResult:
        """Fit from a landmark box ``(x, y, w, h)`` or an initial shape ``(N, 2)``.

        `criteria` is OpenCV's ``(type, max_iter, eps)`` per level;
        `n_starts` the hypotheses tried from a box; `regress` moves the start
        by a learnt regression first (models without one refuse True).
        """

    def residual_range(self) -> tuple[float, float]:
        """``(good, unrelated)``: typical :attr:`FitResult.residual` of a good fit and of a fit to
        something unlike the model (``(0, inf)`` when the residual is not on such a scale)."""


@runtime_checkable
class LandmarkModel(Protocol):
    """A learnt model of a family of landmarked shapes.

    Attributes
    ----------
    kind : str
        One of :data:`MODEL_KINDS`.
    shape_model : aam.ShapeModel
    meta : dict
        Training information; ``meta["box_init"]`` holds the box relations
        (:mod:`aam.boxes`), ``meta["tracking"]`` calibrated tracker thresholds.
    n_points : int
    contours : list of (tuple of int, bool)
    """

    kind: str
    meta: dict

    @property
    def n_points(self) -> int: ...

    @property
    def contours(self) -> list: ...

    def shape_from_box(self, box, kind: str = "landmarks") -> np.ndarray:
        """The mean shape placed in a box, as training learnt it (`kind`: ``"landmarks"`` or ``"detector"``)."""

    def fitter(self, **options) -> LandmarkFitter:
        """A fitter with the model's own options (an AAM's method, prior, mode counts, levels)."""

    def fit(self, image: np.ndarray, *, box=None, initial_shape=None, **options) -> FitResult:
        """``self.fitter(**model options).fit(image, box=..., initial_shape=..., **fit options)``."""

    def save(self, path: str | os.PathLike) -> None:
        """Write the model file (:mod:`aam.model_file`)."""


def check_calibration(entry, name: str = "calibration") -> dict:
    """A tracker calibration entry (:func:`aam.tracking.calibrate_tracking`) checked: a dict with a
    ``config`` dict and finite non-negative :data:`CALIBRATION_KEYS`.

    Raises
    ------
    ParameterError
        Naming `name` and what is missing or wrong.
    """
    if not isinstance(entry, Mapping) or not isinstance(entry.get("config"), Mapping):
        raise ParameterError(f"{name}: expected a dict with a 'config' dict, got {entry!r:.80}")
    for key in CALIBRATION_KEYS:
        if key not in entry:
            raise ParameterError(f"{name}: no {key!r} threshold")
        as_number(entry[key], f"{name}: {key}", 0.0)
    return dict(entry)


def check_model_meta(meta, name: str = "meta") -> dict:
    """A model's training metadata checked where fits and tracking read it: the box relations of
    ``box_init`` (:func:`aam.boxes.check_relation`; the detector's may be None), a positive
    ``mean_training_scale`` and the tracker calibrations of ``tracking``, when present.

    Raises
    ------
    ParameterTypeError
        For a `meta` that is no dict.
    ParameterError
        Naming the entry at fault.
    """
    if meta is None:
        return {}
    if not isinstance(meta, Mapping):
        raise ParameterTypeError(f"{name}: expected a dict, got {type(meta).__name__}")
    relations = meta.get("box_init")
    if relations is not None:
        if not isinstance(relations, Mapping):
            raise ParameterError(f"{name}: box_init: expected a dict of box relations, got {relations!r:.80}")
        for kind in BOX_KINDS:
            relation = relations.get(kind)
            if relation is not None or kind == "landmarks":
                check_relation(relation, f"{name}: box_init[{kind!r}]")
        detector = relations.get("detector_name")
        if detector is not None and detector not in DETECTORS:
            raise ParameterError(f"{name}: box_init: unknown detector_name {detector!r:.80}; "
                                 f"known: {', '.join(DETECTORS)}")
    defaults = meta.get("fit_defaults")
    if defaults is not None:
        weights = defaults.get("prior_weight", {}) if isinstance(defaults, Mapping) else {}
        if not isinstance(weights, Mapping):
            raise ParameterError(f"{name}: fit_defaults: prior_weight: expected {{method: weight}}, got {weights!r:.80}")
        for method, weight in weights.items():
            if method not in ("aic", "sic", "poic"):
                raise ParameterError(f"{name}: fit_defaults: prior_weight: unknown method {method!r:.20}")
            as_number(weight, f"{name}: fit_defaults: prior_weight[{method!r}]", 0.0, MAX_PRIOR_WEIGHT)
        modes = defaults.get("appearance_modes", {}) if isinstance(defaults, Mapping) else None
        if not isinstance(modes, Mapping):
            raise ParameterError(f"{name}: fit_defaults: expected {{'appearance_modes': {{method: [coarsest, finer]}}}}, "
                                 f"got {defaults!r:.80}")
        for method, counts in modes.items():
            if method not in ("aic", "sic", "poic") or not isinstance(counts, (list, tuple)) or len(counts) != 2:
                raise ParameterError(f"{name}: fit_defaults: appearance_modes: expected method: [coarsest, finer], "
                                     f"got {method!r:.20}: {counts!r:.40}")
            for count in counts:
                as_count(count, f"{name}: fit_defaults: appearance_modes[{method!r}]", 1)
    if "mean_training_scale" in meta:
        as_number(meta["mean_training_scale"], f"{name}: mean_training_scale", 0.0, open_minimum=True)
    tracking = meta.get("tracking")
    if tracking is not None:
        calibrations = tracking.get("calibrations", []) if isinstance(tracking, Mapping) else None
        if not isinstance(calibrations, list):
            raise ParameterError(f"{name}: tracking: expected {{'calibrations': [...]}}, got {tracking!r:.80}")
        for i, entry in enumerate(calibrations):
            check_calibration(entry, f"{name}: tracking calibration {i}")
    return dict(meta)


@contextlib.contextmanager
def model_file_errors(path: str, kind: str) -> Iterator[None]:
    """Turn what goes wrong while a model of `kind` is built from the file `path` (a ``from_model_file``)
    into one :class:`~aam.errors.ModelFileError` naming the file: a check's message, a missing entry or array,
    an entry of the wrong type."""
    try:
        yield
    except ModelFileError:
        raise
    except AAMError as exc:
        raise ModelFileError(f"{path}: {exc}") from None
    except KeyError as exc:
        raise ModelFileError(f"{path}: incomplete {kind} model file (no {exc})") from None
    except (TypeError, ValueError, IndexError, AttributeError) as exc:
        raise ModelFileError(f"{path}: inconsistent {kind} model file ({type(exc).__name__}: {exc})") from None
