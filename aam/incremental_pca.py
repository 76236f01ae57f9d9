"""Principal component analysis of samples that come in batches, never all held at once.

The sequential Karhunen-Loeve update (Levy and Lindenbaum 2000, with the mean
update of Ross et al. 2008, as scikit-learn's ``IncrementalPCA``): the leading
`n_carried` directions, scaled by their singular values, are stacked with the
new batch (centred on its own mean) and a row for the shift of the mean, and
that small matrix is decomposed again. The mean and the total variance are
exact; the directions are those of the data up to what the discarded
directions held, so carrying about twice the modes finally kept gives them to
float32 precision on face textures (``benchmarks/train_memory.py`` compares
it with :meth:`aam.pca.PCA.fit` on IMM and LFPW).

Examples
--------
>>> rng = np.random.default_rng(0)
>>> data = rng.normal(size=(300, 1)) * [3.0, 1.0, 0.0] + rng.normal(0, 0.01, (300, 3))
>>> online = IncrementalPCA(n_carried=2)
>>> for batch in np.split(data, 6):
...     online.add(batch)
>>> pca, exact = online.pca(variance=0.99), PCA.fit(data, variance=0.99)
>>> pca.n_modes, bool(np.allclose(pca.mean, exact.mean)), bool(np.isclose(pca.sigmas[0], exact.sigmas[0]))
(1, True, True)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .errors import ShapeError
from .pca import NO_VARIATION, PCA, modes_kept
from .validation import as_count

__all__ = ["IncrementalPCA"]

#: Directions whose squared singular value is below this fraction of the largest are dropped at each
#: update: found through the Gram matrix of the stacked rows, they would not be orthogonal to float64 precision.
_RELATIVE_FLOOR = 1e-10


class IncrementalPCA:
    """A PCA learnt batch by batch (:meth:`add`), made by :meth:`pca`.

    Parameters
    ----------
    n_carried : int
        Directions carried from one batch to the next (more than the model will keep).
    name : str
        What the samples are, for error messages.
    """

    def __init__(self, n_carried: int, name: str = "data"):
        self.n_carried = as_count(n_carried, "n_carried", minimum=1)
        self.name = name
        self.n = 0
        self.mean = None
        self.scaled = None            # (k, D): the carried directions times their singular values
        self.squares = 0.0            # sum over samples of the squared distance to the mean (exact)
        self.size = 0.0               # sum of the squared values, for the no-variation check

    def add(self, batch: ArrayLike) -> None:
        """Take in a ``(B, D)`` batch of samples.

        Raises
        ------
        ShapeError
            For a batch that is not a finite 2-D array of the first batch's width.
        """
        x = np.asarray(batch, dtype=np.float64)
        if x.ndim != 2 or len(x) == 0 or (self.mean is not None and x.shape[1] != self.mean.size):
            raise ShapeError(f"{self.name}: a batch of shape {x.shape}; expected (B, "
                             f"{'D' if self.mean is None else self.mean.size})")
        if not np.all(np.isfinite(x)):
            raise ShapeError(f"{self.name}: contains NaN or inf")
        m = len(x)
        batch_mean = x.mean(axis=0)
        centred = x - batch_mean
        self.size += float(np.einsum("ij,ij->", x, x))
        if self.mean is None:
            rows, self.mean = centred, batch_mean
            self.squares = float(np.einsum("ij,ij->", centred, centred))
        else:
            n = self.n
            shift = batch_mean - self.mean
            weight = np.sqrt(n * m / (n + m))
            rows = np.vstack([self.scaled, centred, weight * shift[None]])
            self.squares += float(np.einsum("ij,ij->", centred, centred)) + weight ** 2 * float(shift @ shift)
            self.mean = self.mean + shift * (m / (n + m))
        self.n += m
        gram = rows @ rows.T
        w, u = np.linalg.eigh(gram)
        order = np.argsort(w)[::-1][:self.n_carried]
        w, u = w[order], u[:, order]
        kept = w > _RELATIVE_FLOOR * max(float(w[0]), 0.0)
        w, u = w[kept], u[:, kept]
        directions = (u.T @ rows) / np.sqrt(w)[:, None]
        q, r = np.linalg.qr(directions.T)              # orthonormal to float64 precision again
        self.scaled = (q * (np.sqrt(w) * np.sign(np.diag(r)))).T

    def pca(self, *, n_modes: int | None = None, variance: float = 0.98, min_variance: float = 1e-12,
            max_modes: int | None = None) -> PCA:
        """The model of the samples so far, its modes chosen as :meth:`aam.pca.PCA.fit` chooses them.

        Raises
        ------
        ShapeError
            For fewer than 2 samples, or samples that do not vary (:data:`aam.pca.NO_VARIATION`).
        """
        if self.n < 2:
            raise ShapeError(f"{self.name}: need at least 2 samples, got {self.n}")
        if not np.sqrt(self.squares) > NO_VARIATION * np.sqrt(self.size):
            raise ShapeError(f"{self.name}: no variation to model (every sample equals their mean to within "
                             f"{NO_VARIATION:g} of its size)")
        singular = np.linalg.norm(self.scaled, axis=1)
        variances = singular ** 2 / (self.n - 1)
        total = max(self.squares / (self.n - 1), float(variances.sum()))
        k = modes_kept(variances, total, n_modes=n_modes, variance=variance, min_variance=min_variance,
                       max_modes=max_modes)
        return PCA(self.mean, self.scaled[:k] / singular[:k, None], variances[:k], total, self.name)
