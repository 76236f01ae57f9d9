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
>>> PCA.fit(np.ones((5, 3)), name="shapes")
Traceback (most recent call last):
aam.errors.ShapeError: shapes: no variation to model (every sample equals their mean to within 1e-09 of its size)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .errors import ParameterError, ParameterTypeError, ShapeError
from .validation import as_count, as_fraction, as_number

__all__ = ["PCA", "NO_VARIATION", "modes_kept"]

#: Samples whose RMS deviation from their mean is at most this fraction of their RMS size do not
#: vary: what is left is float rounding (identical shapes aligned by Procrustes differ by ~1e-16),
#: and modes of it would have sigmas of ~1e-16 and Mahalanobis distances of ~1e14 for any new sample.
NO_VARIATION = 1e-9
#: Slack of the checks of a model's arrays (orthonormal modes, variances within the total): float32 modes.
_TOLERANCE = 1e-3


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

    def __init__(self, mean: ArrayLike, components: ArrayLike, variances: ArrayLike, total_variance: float,
                 name: str = "pca"):
        try:
            self.mean = np.asarray(mean, dtype=np.float64)
            components = np.asarray(components)
            # float32 modes are kept as they are (large texture models); anything else is float64
            self.components = components if components.dtype == np.float32 else components.astype(np.float64)
            self.variances = np.asarray(variances, dtype=np.float64)
            self.total_variance = float(total_variance)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"{name}: arrays that are not numeric ({exc})") from None
        self.check(name)

    def check(self, name: str = "pca") -> None:
        """Check the model is one: a finite ``(D,)`` mean, ``(K, D)`` orthonormal finite modes, ``(K,)``
        positive finite variances within a finite total.

        Raises
        ------
        ParameterError
            Naming `name` and what is wrong.
        """
        mean, comps, var = self.mean, self.components, self.variances
        if mean.ndim != 1 or mean.size == 0:
            raise ParameterError(f"{name}: mean of shape {mean.shape}; expected (D,)")
        if comps.ndim != 2 or comps.shape[1] != mean.size or var.shape != (len(comps),):
            raise ParameterError(f"{name}: modes of shape {comps.shape} and variances of shape {var.shape}; "
                                 f"expected (K, {mean.size}) and (K,)")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(comps))):
            raise ParameterError(f"{name}: mean or modes not finite")
        if not (np.all(np.isfinite(var)) and np.all(var > 0)):
            raise ParameterError(f"{name}: variances must be positive and finite, got {var[:5].tolist()}...")
        total = self.total_variance
        if not (np.isfinite(total) and total >= var.sum() * (1 - _TOLERANCE)):
            raise ParameterError(f"{name}: total variance {total} is less than its modes' ({var.sum()})")
        # (in the modes' own precision: a float32 product errs by 1e-6, far inside the tolerance, in a fifth of the time)
        if len(comps) and np.abs(comps @ comps.T - np.eye(len(comps))).max() > _TOLERANCE:
            raise ParameterError(f"{name}: the modes are not orthonormal")

    @classmethod
    def fit(cls, data: ArrayLike, *, n_modes: int | None = None, variance: float = 0.98, min_variance: float = 1e-12,
            max_modes: int | None = None, name: str = "data") -> PCA:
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
        name : str
            What the samples are, for error messages.

        Raises
        ------
        ShapeError
            For data that is not a finite (M, D) array of M >= 2 samples, or samples that do not
            vary (:data:`NO_VARIATION`): there is nothing to model.
        ParameterError
            For a bad option.
        """
        n_modes = None if n_modes is None else as_count(n_modes, "n_modes")
        variance = as_fraction(variance, "variance")
        min_variance = as_number(min_variance, "min_variance", 0.0, 1.0, open_maximum=True)
        max_modes = None if max_modes is None else as_count(max_modes, "max_modes")
        try:
            data = np.asarray(data, dtype=np.float64)
        except (TypeError, ValueError):
            raise ShapeError(f"{name}: not a numeric array") from None
        if data.ndim != 2 or data.shape[0] < 2 or data.shape[1] < 1:
            raise ShapeError(f"{name}: need an (M, D) array with M >= 2, got shape {data.shape}")
        if not np.all(np.isfinite(data)):
            raise ShapeError(f"{name}: contains NaN or inf")
        mean = data.mean(axis=0)
        centred = data - mean
        size = float(np.sqrt(np.mean(data ** 2)))
        if not np.sqrt(np.mean(centred ** 2)) > NO_VARIATION * size:
            raise ShapeError(f"{name}: no variation to model (every sample equals their mean to within "
                             f"{NO_VARIATION:g} of its size)")
        wide = len(data) < data.shape[1]
        if wide:
            # fewer samples than values (textures): the eigenvectors of the samples' M x M Gram matrix, the
            # modes made of the ones kept (805 LFPW textures of 4,976 values: 0.3 s, against 3.4 s for the SVD)
            squares, u = np.linalg.eigh(centred @ centred.T)
            squares, u = squares[::-1], u[:, ::-1]
            squares[squares <= len(data) * np.finfo(float).eps * max(squares[0], 0.0)] = 0.0   # rounding: none
            var = squares / (len(data) - 1)
        else:
            _, s, vt = np.linalg.svd(centred, full_matrices=False)
            var = s ** 2 / (len(data) - 1)
        total = var.sum()
        n_modes = modes_kept(var, total, n_modes=n_modes, variance=variance, min_variance=min_variance,
                             max_modes=max_modes)
        if wide:                               # (a mode kept has squares > 0)
            vt = (u[:, :n_modes].T @ centred) / np.sqrt(squares[:n_modes])[:, None]
        return cls(mean, vt[:n_modes], var[:n_modes], total, name)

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
        try:
            c = np.asarray(c, dtype=np.float64)
        except (TypeError, ValueError):
            raise ParameterTypeError(f"coordinates: expected numbers, got {c!r:.80}") from None
        if c.ndim == 0 or c.shape[-1] > self.n_modes:
            raise ShapeError(f"coordinates: {c.shape[-1] if c.ndim else 'a scalar'} given, the model has "
                             f"{self.n_modes} modes")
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
        try:
            x = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise ParameterTypeError(f"sample: expected numbers, got {x!r:.80}") from None
        if x.ndim == 0 or x.shape[-1] != self.mean.shape[0]:
            raise ShapeError(f"sample: expected length {self.mean.shape[0]}, got shape {x.shape}")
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
        """The model written by :meth:`to_arrays`, checked (:meth:`check`; errors name `prefix`)."""
        name = prefix.rstrip("_")
        try:
            return cls(arrays[f"{prefix}mean"], arrays[f"{prefix}components"],
                       arrays[f"{prefix}variances"], arrays[f"{prefix}total_variance"], name)
        except KeyError as exc:
            raise ParameterError(f"{name}: missing array {exc}") from None


def modes_kept(variances: np.ndarray, total: float, *, n_modes: int | None = None, variance: float = 0.98,
               min_variance: float = 1e-12, max_modes: int | None = None) -> int:
    """How many of the leading `variances` (decreasing) :meth:`PCA.fit` keeps, of a `total` variance:
    `n_modes`, else the fewest explaining `variance` of the total; never one of a relative variance
    at most `min_variance`, never more than `max_modes`.

    >>> modes_kept(np.array([6.0, 3.0, 1.0]), 10.0, variance=0.9)
    2
    """
    keep = int(np.sum(variances > min_variance * total))
    if n_modes is None:
        ratio = np.cumsum(variances) / total
        n_modes = int(np.searchsorted(ratio, variance - 1e-12) + 1)
    return int(min(n_modes, keep, max_modes if max_modes is not None else keep))
