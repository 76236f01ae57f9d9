"""Combined appearance model (Cootes, Edwards & Taylor 2001).

Shape coordinates and texture coordinates of the training set are stacked,
the shape part weighted so that a unit of shape change counts as much as the
texture change it brings, and one more PCA over the stack captures how shape
and texture vary together::

    [r * sigma_s * c ; tau * b] = Q (lambda * a)
"""

import numpy as np

from .errors import ShapeError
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

    def __init__(self, pca, shape_sigmas, texture_sigmas, shape_weight):
        self.pca = pca
        self.shape_sigmas = np.asarray(shape_sigmas, dtype=np.float64)
        self.texture_sigmas = np.asarray(texture_sigmas, dtype=np.float64)
        self.shape_weight = float(shape_weight)

    @classmethod
    def train(cls, shape_params, texture_params, shape_sigmas, texture_sigmas,
              n_modes=None, variance=0.98):
        """Learn the combined model from per-sample parameters (sigma units).

        Parameters
        ----------
        shape_params : (M, Ks) array_like
        texture_params : (M, Kt) array_like
        shape_sigmas : (Ks,) array_like
        texture_sigmas : (Kt,) array_like
        """
        cs = np.asarray(shape_params, dtype=np.float64)
        bt = np.asarray(texture_params, dtype=np.float64)
        shape_sigmas = np.asarray(shape_sigmas, dtype=np.float64)
        texture_sigmas = np.asarray(texture_sigmas, dtype=np.float64)
        if cs.ndim != 2 or bt.ndim != 2 or len(cs) != len(bt):
            raise ShapeError(f"shape_params {cs.shape} and texture_params {bt.shape} must be (M, K) with equal M")
        if cs.shape[1] != len(shape_sigmas) or bt.shape[1] != len(texture_sigmas):
            raise ShapeError("parameter and sigma counts disagree")
        shape_var = np.sum(shape_sigmas ** 2)
        weight = np.sqrt(np.sum(texture_sigmas ** 2) / shape_var) if shape_var > 0 else 1.0
        joint = np.hstack([weight * cs * shape_sigmas, bt * texture_sigmas])
        pca = PCA.fit(joint, n_modes=n_modes, variance=variance)
        return cls(pca, shape_sigmas, texture_sigmas, weight)

    @property
    def n_modes(self):
        return self.pca.n_modes

    @property
    def sigmas(self):
        return self.pca.sigmas

    def instance(self, a=()):
        """Shape and texture coordinates ``(c, b)`` (sigma units) of combined coordinates `a`."""
        joint = self.pca.instance(np.asarray(a, dtype=np.float64))
        ks = len(self.shape_sigmas)
        c = joint[:ks] / (self.shape_weight * self.shape_sigmas)
        b = joint[ks:] / self.texture_sigmas
        return c, b

    def project(self, c, b):
        """Combined coordinates `a` (sigma units) of shape and texture coordinates."""
        c = np.asarray(c, dtype=np.float64)
        b = np.asarray(b, dtype=np.float64)
        if c.shape != self.shape_sigmas.shape or b.shape != self.texture_sigmas.shape:
            raise ShapeError(f"expected {len(self.shape_sigmas)} shape and {len(self.texture_sigmas)} "
                             f"texture coordinates, got {c.shape} and {b.shape}")
        joint = np.concatenate([self.shape_weight * c * self.shape_sigmas, b * self.texture_sigmas])
        return self.pca.project(joint)

    def to_arrays(self, prefix):
        arrays = self.pca.to_arrays(prefix)
        arrays[f"{prefix}shape_sigmas"] = self.shape_sigmas
        arrays[f"{prefix}texture_sigmas"] = self.texture_sigmas
        arrays[f"{prefix}shape_weight"] = np.array(self.shape_weight)
        return arrays

    @classmethod
    def from_arrays(cls, arrays, prefix):
        return cls(PCA.from_arrays(arrays, prefix), arrays[f"{prefix}shape_sigmas"],
                   arrays[f"{prefix}texture_sigmas"], arrays[f"{prefix}shape_weight"])
