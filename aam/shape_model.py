"""Statistical shape model: mean shape plus modes in units of standard deviation.

``s(c) = s_mean + sum_k c_k sigma_k e_k``, then a similarity ``pose`` places
it in the image. The model lives in a normalised frame (the Procrustes mean:
centred, unit norm) and its modes are exactly orthogonal to the four
similarity directions at the mean, so pose and shape never compete.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .errors import ParameterTypeError, ShapeError
from .geometry import apply_similarity, as_similarity, fit_similarity, invert_similarity
from .landmarks.contours import validate_contours
from .limits import MAX_ITERATIONS, MAX_POINTS
from .pca import PCA
from .procrustes import generalized_procrustes
from .shape_model_loops import project_shapes, shapes_of
from .validation import as_count, as_points, as_vector

__all__ = ["ShapeModel", "similarity_basis", "chi_bound", "project_shapes", "shapes_of"]


def chi_bound(quantile: float, k: int) -> float:
    """``sqrt(chi2.ppf(quantile, k))``: the radius ``|c|`` holding `quantile` of the shapes of a
    k-mode model (coordinates in sigma units are standard normal). 0 for ``k = 0``.

    Examples
    --------
    >>> round(chi_bound(0.99, 1), 4)                 # 99% of a normal lies within 2.5758 sigmas
    2.5758
    """
    from scipy.special import gammaincinv       # here, not at the top: scipy.special takes 0.2-0.4 s to
                                                # import, and only the ASM and the tracker need it
    return float(np.sqrt(2.0 * gammaincinv(0.5 * k, quantile))) if k > 0 else 0.0


def similarity_basis(shape: ArrayLike) -> np.ndarray:
    """Orthonormal basis ``(4, 2N)`` of the similarity motions of `shape`.

    The rows are scale+rotation ``(x, y)``, ``(-y, x)`` about the centroid and
    the two translations, each flattened as ``x0, y0, x1, y1, ...`` and
    orthonormalised (Matthews & Baker 2004).
    """
    shape = np.asarray(shape, dtype=np.float64)
    centred = shape - shape.mean(axis=0)
    n = len(shape)
    rows = np.stack([
        centred.ravel(),
        np.stack([-centred[:, 1], centred[:, 0]], axis=1).ravel(),
        np.tile([1.0, 0.0], n),
        np.tile([0.0, 1.0], n),
    ])
    q, _ = np.linalg.qr(rows.T)
    # QR may flip signs; keep each row pointing as its source direction.
    q = q.T * np.sign(np.sum(q.T * rows, axis=1))[:, None]
    return q


class ShapeModel:
    """Point distribution model of a family of shapes.

    Attributes
    ----------
    mean : (N, 2) ndarray
        Procrustes mean (centred, unit Frobenius norm).
    modes : (K, N, 2) ndarray
        Orthonormal deformation modes.
    sigmas : (K,) ndarray
        Standard deviation of the training shapes along each mode.
    explained_variance_ratio : (K,) ndarray
    contours : list of (tuple of int, bool)
        The model's contours ``(indices, closed)``, for drawing and normals.
    """

    def __init__(self, pca: PCA, contours=None):
        if not isinstance(pca, PCA):
            raise ParameterTypeError(f"pca: expected an aam.pca.PCA, got {type(pca).__name__}")
        size = pca.mean.size
        if size % 2 or not 2 <= size // 2 <= MAX_POINTS:
            raise ShapeError(f"shape model: a mean of {size} values is not 2 to {MAX_POINTS} (x, y) points "
                             f"(aam.limits.MAX_POINTS)")
        as_points(pca.mean.reshape(-1, 2), name="shape model: mean", spread=True)
        self.pca = pca
        self.contours = validate_contours(contours or [], size // 2)
        self._projection = self._make_projection_arrays()

    @classmethod
    def train(cls, shapes, *, n_modes: int | None = None, variance: float = 0.98, contours=None) -> ShapeModel:
        """Learn a shape model from landmarked shapes.

        Parameters
        ----------
        shapes : sequence of (N, 2) array_like
            Corresponding landmarks, in pixels.
        n_modes : int, optional
            Number of modes to keep (overrides `variance`).
        variance : float
            Fraction of the shape variance to keep.
        contours : list of (indices, closed), optional

        Raises
        ------
        ShapeError
            For shapes that are not ``(N, 2)`` point sets of one N, or that differ by no more than
            translation, rotation and scale (:data:`aam.pca.NO_VARIATION`): there is no shape
            variation to model.

        Examples
        --------
        >>> rng = np.random.default_rng(0)
        >>> base = np.array([[0, 0], [2, 0], [2, 1], [0, 1]], float)
        >>> shapes = [base + rng.normal(0, 0.05, base.shape) for _ in range(20)]
        >>> model = ShapeModel.train(shapes, n_modes=2)
        >>> c = np.array([1.0, -0.5])
        >>> c_back, pose = model.project(model.instance(c, pose=[80, 0, 100, 50]))
        >>> np.allclose(c_back, c)
        True
        """
        n_modes = None if n_modes is None else as_count(n_modes, "n_modes")
        gpa = generalized_procrustes(shapes)
        mean = gpa.mean
        n = len(mean)
        contours = validate_contours(contours or [], n)
        # Remove what is left of similarity at the mean, so modes are pure shape.
        sim = similarity_basis(mean)
        dev = gpa.aligned.reshape(len(gpa.aligned), 2 * n) - mean.ravel()
        dev -= (dev @ sim.T) @ sim
        pca = PCA.fit(dev + mean.ravel(), n_modes=n_modes, variance=variance,
                      name="shapes (aligned for translation, rotation and scale)")
        pca.mean = mean.ravel().copy()
        return cls(pca, contours)

    # -- basic properties -------------------------------------------------
    @property
    def mean(self) -> np.ndarray:
        """The mean shape ``(N, 2)`` (centred, unit norm)."""
        return self.pca.mean.reshape(-1, 2)

    @property
    def n_points(self) -> int:
        """Number of landmarks."""
        return self.pca.mean.shape[0] // 2

    @property
    def n_modes(self) -> int:
        """Number of modes."""
        return self.pca.n_modes

    @property
    def modes(self) -> np.ndarray:
        """The orthonormal modes ``(K, N, 2)``."""
        return self.pca.components.reshape(self.n_modes, -1, 2)

    @property
    def sigmas(self) -> np.ndarray:
        """Standard deviation of the training shapes along each mode."""
        return self.pca.sigmas

    @property
    def explained_variance_ratio(self) -> np.ndarray:
        """Fraction of the shape variance each mode explains."""
        return self.pca.explained_variance_ratio

    def similarity_basis(self) -> np.ndarray:
        """Orthonormal ``(4, 2N)`` similarity basis at the mean; see :func:`similarity_basis`."""
        return similarity_basis(self.mean)

    # -- model <-> points -------------------------------------------------
    def instance(self, c: ArrayLike = (), pose: ArrayLike | None = None) -> np.ndarray:
        """Return the shape with coordinates `c` (sigma units), optionally posed.

        Parameters
        ----------
        c : (K,) array_like
            Shape coordinates; missing trailing values are zero.
        pose : (4,) array_like, optional
            Similarity ``(a, b, tx, ty)`` to image coordinates.
        """
        shape = self.pca.instance(c).reshape(-1, 2)
        if pose is not None:
            shape = apply_similarity(shape, as_similarity(pose, "pose"))
        return shape

    def project(self, points: ArrayLike, *, n_iter: int = 10, weights: ArrayLike | None = None,
                start: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Return the model coordinates and pose that best explain `points`.

        Parameters
        ----------
        points : (N, 2) array_like
        n_iter : int
            Alternations of pose and shape fitting.
        weights : (N,) array_like, optional
            Per-point confidence, used for the pose.
        start : (K,) array_like, optional
            Coordinates to start the alternation from (the first K modes;
            zero by default): near the answer, fewer alternations suffice.

        Returns
        -------
        c : (K,) ndarray
            Coordinates in sigma units.
        pose : (4,) ndarray
            Similarity ``(a, b, tx, ty)`` from the model frame to `points`.
        """
        points = as_points(points, n_points=self.n_points, name="points", spread=True)
        n_iter = as_count(n_iter, "n_iter", 1, MAX_ITERATIONS, "aam.limits.MAX_ITERATIONS")
        arrays = self.projection_arrays() if weights is None else None
        c = np.zeros(self.n_modes)
        if start is not None:
            start = as_vector(start, "start", flat=True)[: self.n_modes]
            c[: len(start)] = start
        if arrays is not None:                  # the compiled alternation (same steps, no early stop)
            c_out, pose = np.zeros((1, self.n_modes)), np.empty((1, 4))
            project_shapes(points[None], c[None], *arrays, n_iter, c_out, pose)
            return c_out[0], pose[0]
        if weights is not None:
            weights = as_vector(weights, "weights", length=self.n_points)
            if np.any(weights < 0) or not weights.sum() > 0:
                raise ShapeError("weights: expected non-negative values, not all zero")
        for _ in range(n_iter):
            pose = fit_similarity(self.instance(c), points, weights)
            local = apply_similarity(points, invert_similarity(pose))
            c_new = self.pca.project(local.ravel())
            if np.allclose(c_new, c, atol=1e-10, rtol=0):
                c = c_new
                break
            c = c_new
        pose = fit_similarity(self.instance(c), points, weights)
        return c, pose

    def projection_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """``(mean_flat, scaled_modes, unscaled_modes)`` for :func:`project_shapes`,
        or None for a model (say, from someone else's file) whose mean is not
        centred or whose modes are not orthogonal to the mean and the
        translations, which that kernel assumes."""
        return self._projection

    def _make_projection_arrays(self):
        mean = self.pca.mean
        comps, sigmas = self.pca.components, self.sigmas
        sim = similarity_basis(self.mean)[[0, 2, 3]]               # the mean's direction, translations
        ok = (np.abs(self.mean.mean(axis=0)).max() <= 1e-9 * max(np.abs(mean).max(), 1e-300)
              and (self.n_modes == 0 or np.abs(comps @ sim.T).max() <= 1e-8) and np.all(sigmas > 0))
        if not ok:
            return None
        return (np.ascontiguousarray(mean, dtype=np.float64), np.ascontiguousarray(comps * sigmas[:, None]),
                np.ascontiguousarray((comps / sigmas[:, None]).T))

    def mahalanobis(self, points: ArrayLike) -> float:
        """Mahalanobis distance ``sqrt(sum c_k**2)`` of `points` in the model."""
        c, _ = self.project(points)
        return float(np.sqrt(np.sum(c ** 2)))

    def plausibility(self, points: ArrayLike) -> tuple[float, float]:
        """Return ``(mahalanobis, residual)`` of `points`.

        `residual` is the RMS distance, in the units of `points`, between the
        points and their best model reconstruction: shapes the modes cannot
        express have a large residual even when their Mahalanobis is small.
        """
        c, pose = self.project(points)
        recon = self.instance(c, pose)
        residual = float(np.sqrt(np.mean(np.sum((recon - points) ** 2, axis=1))))
        return float(np.sqrt(np.sum(c ** 2))), residual

    # -- serialisation ----------------------------------------------------
    def to_arrays(self, prefix: str = "shape_") -> dict:
        """The model's arrays, keyed ``prefix + name`` (for a model file)."""
        return self.pca.to_arrays(prefix)

    @classmethod
    def from_arrays(cls, arrays: dict, prefix: str = "shape_", contours=None) -> ShapeModel:
        """The model written by :meth:`to_arrays`, checked (:meth:`aam.pca.PCA.check`)."""
        return cls(PCA.from_arrays(arrays, prefix), contours)
