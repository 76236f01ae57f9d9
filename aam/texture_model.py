"""Shape-free texture model: PCA of textures sampled on the reference frame.

Each texture is first normalised photometrically (zero mean, unit standard
deviation over its pixels), which removes global gain and bias of the
lighting. Then ``t(b) = t_mean + sum_k b_k tau_k a_k`` with `b` in sigma units.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike

from .errors import ParameterError, ParameterTypeError, ShapeError
from .incremental_pca import IncrementalPCA
from .pca import PCA
from .texture_model_loops import normalise_rows
from .validation import as_count, as_list

__all__ = ["TextureModel", "TextureAccumulator", "normalise_texture", "normalise_textures", "normalise_rows"]


def normalise_texture(texture: ArrayLike) -> tuple[np.ndarray, tuple[float, float]]:
    """Return `texture` with zero mean and unit standard deviation, and ``(mean, std)``.

    A flat texture (std 0) is only centred.
    """
    t = np.asarray(texture, dtype=np.float64)
    mean = t.mean()
    std = t.std()
    if not np.isfinite(std):
        raise ShapeError("texture: contains NaN or inf")
    if std < 1e-12:
        return t - mean, (float(mean), 1.0)
    return (t - mean) / std, (float(mean), float(std))


def normalise_textures(textures: np.ndarray) -> np.ndarray:
    """Each of K textures (rows of a ``(K, ...)`` array) to zero mean and unit standard deviation,
    as a new float32 ``(K, D)`` array (:func:`normalise_rows`, compiled): the fits' photometric
    normalisation."""
    flat = np.ascontiguousarray(textures.reshape(len(textures), -1), dtype=np.float32)
    out = np.empty_like(flat)
    normalise_rows(flat, out)
    return out


class TextureModel:
    """PCA of photometrically normalised textures on one reference frame.

    Attributes
    ----------
    mean : (P,) or (P, C) ndarray
        Mean normalised texture.
    modes : (K, P) or (K, P, C) ndarray
        Orthonormal texture modes.
    sigmas : (K,) ndarray
    intensity : (2,) ndarray
        Average ``(mean, std)`` of the raw training textures, to turn a
        normalised texture back into gray levels.
    """

    def __init__(self, pca: PCA, texture_shape: tuple[int, ...], intensity: ArrayLike = (0.0, 1.0)):
        if not isinstance(pca, PCA):
            raise ParameterTypeError(f"pca: expected an aam.pca.PCA, got {type(pca).__name__}")
        dims = as_list(texture_shape, "texture_shape")
        if len(dims) not in (1, 2):
            raise ParameterError(f"texture_shape: expected (P,) or (P, C), got {texture_shape!r}")
        self.texture_shape = tuple(as_count(v, "texture_shape", minimum=1) for v in dims)
        if int(np.prod(self.texture_shape)) != pca.mean.size:
            raise ParameterError(f"texture_shape: {self.texture_shape} does not hold the model's {pca.mean.size} "
                                 f"values")
        try:
            self.intensity = np.asarray(intensity, dtype=np.float64)
        except (TypeError, ValueError):
            raise ParameterTypeError(f"intensity: expected (mean, std), got {intensity!r}") from None
        if self.intensity.shape != (2,) or not (np.all(np.isfinite(self.intensity)) and self.intensity[1] > 0):
            raise ParameterError(f"intensity: expected a finite (mean, std) with std > 0, got {intensity!r}")
        self.pca = pca
        self._pinv = None           # the photometric projection's pseudo-inverse, made when first needed

    @classmethod
    def train(cls, textures: ArrayLike, *, n_modes: int | None = None, variance: float = 0.98,
              max_modes: int | None = 150) -> TextureModel:
        """Learn the model from raw sampled textures.

        Parameters
        ----------
        textures : (M, P) or (M, P, C) array_like
            Textures sampled by :meth:`aam.PiecewiseAffineWarp.sample`.
        n_modes : int, optional
        variance : float
        max_modes : int, optional
            Cap on the modes kept (dense features such as IGO spread their
            variance over hundreds of modes; fitters use far fewer). The
            modes are stored as float32.
        """
        textures = _as_textures(textures)
        if len(textures) < 2:
            raise ShapeError(f"textures: need at least 2 textures, got shape {textures.shape}")
        rows, stats = _normalised_rows(textures)
        pca = PCA.fit(rows, n_modes=n_modes, variance=variance, max_modes=max_modes, name="textures (normalised)")
        pca.components = pca.components.astype(np.float32)
        return cls(pca, textures.shape[1:], stats.mean(axis=0))

    @classmethod
    def train_batches(cls, batches: Iterable[ArrayLike], *, n_modes: int | None = None, variance: float = 0.98,
                      max_modes: int | None = 150) -> TextureModel:
        """Learn the model from raw textures that come in batches (each ``(B, P)`` or ``(B, P, C)``),
        never all held: :class:`~aam.incremental_pca.IncrementalPCA`, carrying twice the modes kept
        (`n_modes`, else `max_modes`, else 250; :class:`TextureAccumulator`). The options are those of :meth:`train`.

        >>> rng = np.random.default_rng(0)
        >>> textures = rng.normal(size=(40, 1)) * rng.normal(size=50) + rng.normal(size=(40, 50))
        >>> online = TextureModel.train_batches(np.split(textures, 4), max_modes=5)
        >>> exact = TextureModel.train(textures, max_modes=5)
        >>> bool(np.abs(np.abs(online.modes[0] @ exact.modes[0]) - 1) < 1e-4)
        True
        """
        accumulator = TextureAccumulator(n_modes=n_modes, variance=variance, max_modes=max_modes)
        for batch in batches:
            accumulator.add(batch)
        return accumulator.model()

    @property
    def n_modes(self) -> int:
        """Number of texture modes."""
        return self.pca.n_modes

    @property
    def mean(self) -> np.ndarray:
        """The mean normalised texture, of `texture_shape`."""
        return self.pca.mean.reshape(self.texture_shape)

    @property
    def modes(self) -> np.ndarray:
        """The orthonormal modes ``(K,) + texture_shape``."""
        return self.pca.components.reshape((self.n_modes,) + self.texture_shape)

    @property
    def sigmas(self) -> np.ndarray:
        """Standard deviation of the training textures along each mode."""
        return self.pca.sigmas

    @property
    def explained_variance_ratio(self) -> np.ndarray:
        """Fraction of the texture variance each mode explains."""
        return self.pca.explained_variance_ratio

    def instance(self, b: ArrayLike = ()) -> np.ndarray:
        """Normalised texture with coordinates `b` (sigma units)."""
        return self.pca.instance(b).reshape(self.texture_shape)

    def to_intensity(self, texture: ArrayLike) -> np.ndarray:
        """Map a normalised texture to gray levels with the training average gain and bias."""
        try:
            return np.asarray(texture, dtype=np.float64) * self.intensity[1] + self.intensity[0]
        except (TypeError, ValueError):
            raise ShapeError("texture: not a numeric array") from None

    def project(self, texture: ArrayLike, *, return_photometric: bool = False):
        """Coordinates `b` (sigma units) of a raw texture.

        Gain and bias are estimated together with `b`, by least squares of
        ``texture ~ bias + gain * t(b)``, so any texture of the model under
        any lighting gain and bias is recovered exactly.

        Parameters
        ----------
        texture : array_like of shape `texture_shape`
        return_photometric : bool
            Also return ``(gain, bias)``.
        """
        try:
            texture = np.asarray(texture, dtype=np.float64)
        except (TypeError, ValueError):
            raise ShapeError("texture: not a numeric array") from None
        if texture.shape != self.texture_shape:
            raise ShapeError(f"texture: expected shape {self.texture_shape}, got {texture.shape}")
        coef = self._photometric_pinv() @ texture.ravel()
        bias, gain = coef[0], coef[1]
        if gain < 1e-6:               # no sensible contrast: fall back to standardising
            normalised, (bias, gain) = normalise_texture(texture)
            b = self.pca.project(normalised.ravel())
        else:
            b = coef[2:] / (gain * self.sigmas)
        return (b, (float(gain), float(bias))) if return_photometric else b

    def project_many(self, textures: ArrayLike) -> np.ndarray:
        """:meth:`project` of each of M raw textures ``(M,) + texture_shape``, as an ``(M, K)`` array, in one
        product (training projects every training texture).

        >>> rng = np.random.default_rng(0)
        >>> model = TextureModel.train(rng.normal(size=(30, 40)), max_modes=5)
        >>> t = rng.normal(size=(3, 40))
        >>> bool(np.allclose(model.project_many(t), [model.project(x) for x in t]))
        True
        """
        try:
            textures = np.asarray(textures, dtype=np.float64)
        except (TypeError, ValueError):
            raise ShapeError("textures: not a numeric array") from None
        if textures.shape[1:] != self.texture_shape:
            raise ShapeError(f"textures: expected shape (M,) + {self.texture_shape}, got {textures.shape}")
        coef = textures.reshape(len(textures), -1) @ self._photometric_pinv().T
        b = coef[:, 2:] / (np.maximum(coef[:, 1:2], 1e-300) * self.sigmas)
        for i in np.flatnonzero(coef[:, 1] < 1e-6):        # no sensible contrast: as project() does it
            b[i] = self.project(textures[i])
        return b

    def _photometric_pinv(self):
        """The pseudo-inverse of the photometric basis (ones, the mean, the modes as columns), through its
        rows' ``(K + 2)`` square Gram matrix, each row scaled to unit length first (so the Gram matrix's
        conditioning is the basis' own): LFPW's finest level's in 0.02 s against 0.15 s for the SVD."""
        if self._pinv is None:
            basis = np.vstack([np.ones(self.pca.mean.size), self.pca.mean, self.pca.components])
            lengths = np.sqrt(np.einsum("ij,ij->i", basis, basis))
            lengths[lengths == 0] = 1.0
            basis /= lengths[:, None]
            values, vectors = np.linalg.eigh(basis @ basis.T)
            keep = values > values[-1] * PINV_CUTOFF         # (rows that are, to rounding, of the others)
            vectors = vectors[:, keep]
            self._pinv = ((vectors / values[keep]) @ (vectors.T @ basis)) / lengths[:, None]
        return self._pinv

    def to_arrays(self, prefix: str) -> dict:
        """The model's arrays, keyed ``prefix + name`` (for a model file)."""
        arrays = self.pca.to_arrays(prefix)
        arrays[f"{prefix}intensity"] = self.intensity
        return arrays

    @classmethod
    def from_arrays(cls, arrays: dict, prefix: str, texture_shape: tuple[int, ...]) -> TextureModel:
        """The model written by :meth:`to_arrays`, checked."""
        if f"{prefix}intensity" not in arrays:
            raise ParameterError(f"{prefix.rstrip('_')}: missing array '{prefix}intensity'")
        return cls(PCA.from_arrays(arrays, prefix), texture_shape, arrays[f"{prefix}intensity"])


class TextureAccumulator:
    """A :class:`TextureModel` learnt batch by batch, for a caller that makes its textures in a loop of its
    own (:meth:`TextureModel.train_batches` is the loop over an iterable): :meth:`add`, then :meth:`model`.
    The options are :meth:`TextureModel.train`'s."""

    def __init__(self, *, n_modes: int | None = None, variance: float = 0.98, max_modes: int | None = 150):
        self.options = {"n_modes": n_modes, "variance": variance, "max_modes": max_modes}
        self.online = IncrementalPCA(2 * (n_modes or max_modes or 250), name="textures (normalised)")
        self.texture_shape, self.stats = None, []

    def add(self, batch: ArrayLike) -> None:
        """Take in a ``(B, P)`` or ``(B, P, C)`` batch of raw textures."""
        batch = _as_textures(batch)
        if self.texture_shape is None:
            self.texture_shape = batch.shape[1:]
        elif batch.shape[1:] != self.texture_shape:
            raise ShapeError(f"textures: a batch of shape {batch.shape}; the first was of {self.texture_shape}")
        rows, stats = _normalised_rows(batch)
        self.online.add(rows)
        self.stats.append(stats)

    def model(self) -> TextureModel:
        """The model of the textures added."""
        if self.texture_shape is None:
            raise ShapeError("textures: no batch")
        pca = self.online.pca(**self.options)
        pca.components = pca.components.astype(np.float32)
        return TextureModel(pca, self.texture_shape, np.concatenate(self.stats).mean(axis=0))


def _as_textures(textures):
    """`textures` as a float64 ``(M, P)`` or ``(M, P, C)`` array, or `ShapeError`."""
    try:
        textures = np.asarray(textures, dtype=np.float64)
    except (TypeError, ValueError):
        raise ShapeError("textures: not a numeric array") from None
    if textures.ndim not in (2, 3) or len(textures) == 0:
        raise ShapeError(f"textures: expected (M, P) or (M, P, C) textures, got shape {textures.shape}")
    return textures


#: The photometric basis' directions kept in its pseudo-inverse: those of a Gram eigenvalue above this
#: fraction of the largest (a singular value above a millionth of the largest).
PINV_CUTOFF = 1e-12


def _normalised_rows(textures):
    """Each texture normalised (:func:`normalise_texture`) as a row of an ``(M, D)`` array, and each one's
    ``(mean, std)`` as a row of an ``(M, 2)`` one."""
    rows = np.empty((len(textures), textures[0].size))
    stats = np.empty((len(textures), 2))
    for i, t in enumerate(textures):
        n, stats[i] = normalise_texture(t)
        rows[i] = n.ravel()
    return rows, stats
