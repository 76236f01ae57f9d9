"""Shape-free texture model: PCA of textures sampled on the reference frame.

Each texture is first normalised photometrically (zero mean, unit standard
deviation over its pixels), which removes global gain and bias of the
lighting. Then ``t(b) = t_mean + sum_k b_k tau_k a_k`` with `b` in sigma units.
"""

import numpy as np

from .errors import ShapeError
from .pca import PCA

__all__ = ["TextureModel", "normalise_texture"]


def normalise_texture(texture):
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

    def __init__(self, pca, texture_shape, intensity=(0.0, 1.0)):
        self.pca = pca
        self.texture_shape = tuple(int(v) for v in texture_shape)
        self.intensity = np.asarray(intensity, dtype=np.float64)

    @classmethod
    def train(cls, textures, n_modes=None, variance=0.98, max_modes=150):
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
        textures = np.asarray(textures, dtype=np.float64)
        if textures.ndim < 2 or len(textures) < 2:
            raise ShapeError(f"textures: need at least 2 textures, got shape {textures.shape}")
        stats = []
        rows = []
        for t in textures:
            n, ms = normalise_texture(t)
            rows.append(n.ravel())
            stats.append(ms)
        pca = PCA.fit(np.array(rows), n_modes=n_modes, variance=variance, max_modes=max_modes)
        pca.components = pca.components.astype(np.float32)
        return cls(pca, textures.shape[1:], np.mean(stats, axis=0))

    @property
    def n_modes(self):
        return self.pca.n_modes

    @property
    def mean(self):
        return self.pca.mean.reshape(self.texture_shape)

    @property
    def modes(self):
        return self.pca.components.reshape((self.n_modes,) + self.texture_shape)

    @property
    def sigmas(self):
        return self.pca.sigmas

    @property
    def explained_variance_ratio(self):
        return self.pca.explained_variance_ratio

    def instance(self, b=()):
        """Normalised texture with coordinates `b` (sigma units)."""
        return self.pca.instance(np.asarray(b, dtype=np.float64)).reshape(self.texture_shape)

    def to_intensity(self, texture):
        """Map a normalised texture to gray levels with the training average gain and bias."""
        return np.asarray(texture) * self.intensity[1] + self.intensity[0]

    def project(self, texture, return_photometric=False):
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
        texture = np.asarray(texture, dtype=np.float64)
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

    def _photometric_pinv(self):
        if getattr(self, "_pinv", None) is None:
            basis = np.vstack([np.ones(self.pca.mean.size), self.pca.mean, self.pca.components])
            self._pinv = np.linalg.pinv(basis.T)
        return self._pinv

    def to_arrays(self, prefix):
        arrays = self.pca.to_arrays(prefix)
        arrays[f"{prefix}intensity"] = self.intensity
        return arrays

    @classmethod
    def from_arrays(cls, arrays, prefix, texture_shape):
        return cls(PCA.from_arrays(arrays, prefix), texture_shape, arrays[f"{prefix}intensity"])
