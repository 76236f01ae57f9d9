"""Principal component analysis with modes measured in standard deviations.

Examples
--------
>>> rng = np.random.default_rng(0)
>>> data = rng.normal(size=(200, 1)) * [3.0, 1.0, 0.0] + rng.normal(0, 0.01, (200, 3))
>>> pca = PCA.fit(data, variance=0.99)
>>> pca.n_modes, bool(abs(pca.sigmas[0] - 3.16) < 0.3)
(1, True)
>>> c = pca.project(data[:2])                   # coordinates in standard deviations
>>> np.allclose(pca.instance(c), data[:2], atol=0.05)
True
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .errors import AAMError, ParameterError, ShapeError

__all__ = ["PCA"]


class PCA:
    """A linear model ``x = mean + components.T @ (sigmas * c)``.

    `c` are coordinates in units of each mode's standard deviation, so that
    ``sum(c**2)`` is the squared Mahalanobis distance within the model.

    Attributes
    ----------
    mean : (D,) ndarray
    components : (K, D) ndarray
        Orthonormal rows, the modes, by decreasing variance.
    variances : (K,) ndarray
        Variance of the data along each mode.
    total_variance : float
        Variance of the data over all directions (kept or not).
    """

    def __init__(self, mean: ArrayLike, components: ArrayLike, variances: ArrayLike, total_variance: float):
        self.mean = np.asarray(mean, dtype=np.float64)
        components = np.asarray(components)
        # float32 modes are kept as they are (large texture models); anything else is float64
        self.components = components if components.dtype == np.float32 else components.astype(np.float64)
        self.variances = np.asarray(variances, dtype=np.float64)
        self.total_variance = float(total_variance)

    @classmethod
    def fit(cls, data: ArrayLike, *, n_modes: int | None = None, variance: float = 0.98, min_variance: float = 1e-12,
            max_modes: int | None = None) -> PCA:
        """Fit the model to the rows of `data`.

        Parameters
        ----------
        data : (M, D) array_like
            One sample per row.
        n_modes : int, optional
            Number of modes to keep; overrides `variance`.
        variance : float
            Keep the fewest modes explaining at least this fraction of the
            total variance (0 < variance <= 1).
        min_variance : float
            Modes with a relative variance below this are always dropped.
        max_modes : int, optional
            Never keep more than this many modes.
        """
        data = np.asarray(data, dtype=np.float64)
        if data.ndim != 2 or data.shape[0] < 2:
            raise ShapeError(f"data: need an (M, D) array with M >= 2, got shape {data.shape}")
        if not np.all(np.isfinite(data)):
            raise ShapeError("data: contains NaN or inf")
        if not 0 < variance <= 1:
            raise ParameterError(f"variance: must be in (0, 1], got {variance}")
        mean = data.mean(axis=0)
        centred = data - mean
        _, s, vt = np.linalg.svd(centred, full_matrices=False)
        var = s ** 2 / (len(data) - 1)
        total = var.sum()
        if total <= 0:
            raise ShapeError("data: all samples are identical, there is no variation to model")
        keep = int(np.sum(var > min_variance * total))
        if n_modes is None:
            ratio = np.cumsum(var) / total
            n_modes = int(np.searchsorted(ratio, variance - 1e-12) + 1)
        n_modes = int(min(max(n_modes, 0), keep, max_modes if max_modes is not None else keep))
        return cls(mean, vt[:n_modes], var[:n_modes], total)

    @property
    def n_modes(self) -> int:
        return len(self.variances)

    @property
    def sigmas(self) -> np.ndarray:
        """Standard deviation of each mode."""
        return np.sqrt(self.variances)

    @property
    def explained_variance_ratio(self) -> np.ndarray:
        """Fraction of the total variance each mode explains."""
        return self.variances / self.total_variance

    def _check_coords(self, c):
        c = np.asarray(c, dtype=np.float64)
        if c.shape[-1] > self.n_modes:
            raise ShapeError(f"coordinates: {c.shape[-1]} given, the model has {self.n_modes} modes")
        if not np.all(np.isfinite(c)):
            raise ShapeError("coordinates: contain NaN or inf")
        return c

    def instance(self, c: ArrayLike) -> np.ndarray:
        """Return ``mean + sum_k c_k sigma_k e_k``; missing trailing `c` are zero."""
        c = self._check_coords(c)
        k = c.shape[-1]
        return self.mean + (c * self.sigmas[:k]) @ self.components[:k]

    def project(self, x: ArrayLike) -> np.ndarray:
        """Return the coordinates (in sigma units) of `x` in the model."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape[-1] != self.mean.shape[0]:
            raise ShapeError(f"sample: expected length {self.mean.shape[0]}, got {x.shape[-1]}")
        return ((x - self.mean) @ self.components.T) / self.sigmas

    def reconstruct(self, x: ArrayLike) -> np.ndarray:
        """Return the closest point of the model subspace to `x`."""
        return self.instance(self.project(x))

    def to_arrays(self, prefix: str) -> dict:
        """The model's arrays, keyed ``prefix + name`` (for a model file)."""
        return {
            f"{prefix}mean": self.mean,
            f"{prefix}components": self.components,
            f"{prefix}variances": self.variances,
            f"{prefix}total_variance": np.array(self.total_variance),
        }

    @classmethod
    def from_arrays(cls, arrays: dict, prefix: str) -> PCA:
        """The model written by :meth:`to_arrays`."""
        try:
            return cls(arrays[f"{prefix}mean"], arrays[f"{prefix}components"],
                       arrays[f"{prefix}variances"], arrays[f"{prefix}total_variance"])
        except KeyError as exc:
            raise AAMError(f"missing array {exc}") from None
