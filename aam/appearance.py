"""Combined appearance model (Cootes, Edwards & Taylor 2001).

Shape coordinates and texture coordinates of the training set are stacked,
the shape part weighted so that a unit of shape change counts as much as the
texture change it brings, and one more PCA over the stack captures how shape
and texture vary together::

    [r * sigma_s * c ; tau * b] = Q (lambda * a)

Examples
--------
Texture coordinates that follow the shape's need no modes of their own:

>>> rng = np.random.default_rng(0)
>>> c = rng.normal(size=(50, 3))                                    # shape coordinates (sigma units)
>>> b = 0.5 * c[:, :1] + 0.1 * rng.normal(size=(50, 2))             # texture coordinates, mostly c_1
>>> model = AppearanceModel.train(c, b, [2.0, 1.0, 0.5], [5.0, 3.0])
>>> model.n_modes                                                   # 3, not 3 + 2
3
>>> c0, b0 = model.instance(model.project(c[0], b[0]))
>>> bool(np.abs(c0 - c[0]).max() < 0.01 and np.abs(b0 - b[0]).max() < 0.01)
True
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from .errors import ParameterError, ParameterTypeError, ShapeError
from .pca import PCA

__all__ = ["AppearanceModel"]


class AppearanceModel:
    """PCA over joint (shape, texture) parameters.

    Attributes
    ----------
    shape_weight : float
        ``r = sqrt(total texture variance / total shape variance)``.
    shape_sigmas, texture_sigmas : ndarray
        Sigmas of the underlying models, to convert sigma units to raw ones.
    pca : PCA
        Model of the weighted, concatenated raw parameters.
    """

    def __init__(self, pca: PCA, shape_sigmas: ArrayLike, texture_sigmas: ArrayLike, shape_weight: float):
        if not isinstance(pca, PCA):
            raise ParameterTypeError(f"pca: expected an aam.pca.PCA, got {type(pca).__name__}")
        try:
            self.shape_sigmas = np.asarray(shape_sigmas, dtype=np.float64)
            self.texture_sigmas = np.asarray(texture_sigmas, dtype=np.float64)
            self.shape_weight = float(shape_weight)
        except (TypeError, ValueError) as exc:
            raise ParameterTypeError(f"appearance model: sigmas or weight not numeric ({exc})") from None
        for name, sig in (("shape_sigmas", self.shape_sigmas), ("texture_sigmas", self.texture_sigmas)):
            if sig.ndim != 1 or not (np.all(np.isfinite(sig)) and np.all(sig > 0)):
                raise ParameterError(f"{name}: expected positive finite sigmas, got shape {sig.shape}")
        if pca.mean.size != len(self.shape_sigmas) + len(self.texture_sigmas):
            raise ParameterError(f"appearance model: its PCA has {pca.mean.size} dimensions, not the "
                                 f"{len(self.shape_sigmas)} shape + {len(self.texture_sigmas)} texture coordinates")
        if not (np.isfinite(self.shape_weight) and self.shape_weight > 0):
            raise ParameterError(f"shape_weight: expected a positive finite number, got {shape_weight!r}")
        self.pca = pca

    @classmethod
    def train(cls, shape_params: ArrayLike, texture_params: ArrayLike, shape_sigmas: ArrayLike,
              texture_sigmas: ArrayLike, *, n_modes: int | None = None, variance: float = 0.98) -> AppearanceModel:
        """Learn the combined model from per-sample parameters (sigma units).

        Parameters
        ----------
        shape_params : (M, Ks) array_like
            Shape coordinates of each training sample.
        texture_params : (M, Kt) array_like
            Texture coordinates of each training sample.
        shape_sigmas : (Ks,) array_like
            Standard deviations of the shape model's modes.
        texture_sigmas : (Kt,) array_like
            Standard deviations of the texture model's modes.
        n_modes : int, optional
            Combined modes to keep; overrides `variance`.
        variance : float
            Fraction of the joint variance to keep.

        Raises
        ------
        ShapeError
            When the parameter and sigma arrays do not agree in size.
        """
        try:
            cs, bt = np.asarray(shape_params, dtype=np.float64), np.asarray(texture_params, dtype=np.float64)
            shape_sigmas = np.asarray(shape_sigmas, dtype=np.float64)
            texture_sigmas = np.asarray(texture_sigmas, dtype=np.float64)
        except (TypeError, ValueError):
            raise ShapeError("shape_params, texture_params, shape_sigmas, texture_sigmas: not numeric") from None
        if cs.ndim != 2 or bt.ndim != 2 or len(cs) != len(bt):
            raise ShapeError(f"shape_params {cs.shape} and texture_params {bt.shape} must be (M, K) with equal M")
        if cs.shape[1] != len(shape_sigmas) or bt.shape[1] != len(texture_sigmas):
            raise ShapeError("parameter and sigma counts disagree")
        shape_var, texture_var = np.sum(shape_sigmas ** 2), np.sum(texture_sigmas ** 2)
        weight = np.sqrt(texture_var / shape_var) if shape_var > 0 and texture_var > 0 else 1.0
        joint = np.hstack([weight * cs * shape_sigmas, bt * texture_sigmas])
        pca = PCA.fit(joint, n_modes=n_modes, variance=variance, name="appearance parameters")
        return cls(pca, shape_sigmas, texture_sigmas, weight)

    @property
    def n_modes(self) -> int:
        """Number of combined modes."""
        return self.pca.n_modes

    @property
    def sigmas(self) -> np.ndarray:
        """Standard deviation of each combined mode."""
        return self.pca.sigmas

    def instance(self, a: ArrayLike = ()) -> tuple[np.ndarray, np.ndarray]:
        """Shape and texture coordinates ``(c, b)`` (sigma units) of combined coordinates `a`."""
        joint = self.pca.instance(a)
        ks = len(self.shape_sigmas)
        c = joint[:ks] / (self.shape_weight * self.shape_sigmas)
        b = joint[ks:] / self.texture_sigmas
        return c, b

    def project(self, c: ArrayLike, b: ArrayLike) -> np.ndarray:
        """Combined coordinates `a` (sigma units) of shape and texture coordinates."""
        try:
            c, b = np.asarray(c, dtype=np.float64), np.asarray(b, dtype=np.float64)
        except (TypeError, ValueError):
            raise ShapeError("c, b: expected numeric coordinates") from None
        if c.shape != self.shape_sigmas.shape or b.shape != self.texture_sigmas.shape:
            raise ShapeError(f"expected {len(self.shape_sigmas)} shape and {len(self.texture_sigmas)} "
                             f"texture coordinates, got {c.shape} and {b.shape}")
        joint = np.concatenate([self.shape_weight * c * self.shape_sigmas, b * self.texture_sigmas])
        return self.pca.project(joint)

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """The model's arrays, keyed ``prefix + name`` (for a model file)."""
        arrays = self.pca.to_arrays(prefix)
        arrays[f"{prefix}shape_sigmas"] = self.shape_sigmas
        arrays[f"{prefix}texture_sigmas"] = self.texture_sigmas
        arrays[f"{prefix}shape_weight"] = np.array(self.shape_weight)
        return arrays

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], prefix: str) -> AppearanceModel:
        """The model written by :meth:`to_arrays`."""
        try:
            return cls(PCA.from_arrays(arrays, prefix), arrays[f"{prefix}shape_sigmas"],
                       arrays[f"{prefix}texture_sigmas"], arrays[f"{prefix}shape_weight"])
        except KeyError as exc:
            raise ParameterError(f"{prefix.rstrip('_')}: missing array {exc}") from None
