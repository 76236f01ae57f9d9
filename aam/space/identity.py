"""Identity and expression: two little bases of the coordinate space, learnt from several images per person.

Given coordinates ``x`` (shape coordinates, or shape then texture ones, sigma units) of several
images of each of several persons:

- the *expression* basis is the PCA of the within-person deviations ``x - mean of that person``:
  what changes between images of one person (expression, head turn, lighting);
- the *identity* basis is the PCA of the person means, once their part in the expression basis is
  removed: what tells persons apart and does not change within one.

The two are orthogonal, each in its own sigma units: identity coordinates are standard deviations of
the person means, expression coordinates of the within-person deviations. A face reads as
``x = mean + I' (s_i * alpha) + E' (s_e * beta) + rest``; changing ``beta`` and keeping ``alpha`` (and
the rest) is an expression transfer, sweeping ``beta`` animates one identity through expressions.
Compare faces with :meth:`IdentityModel.distance`, the identity difference measured against how much
identity coordinates vary within one person (Edwards, Taylor & Cootes 1998).

Examples
--------
>>> rng = np.random.default_rng(0)
>>> who = rng.normal(size=(20, 6)) * [3, 2, 1, 0, 0, 0]        # persons differ in coordinates 0-2
>>> how = rng.normal(size=(20, 5, 6)) * [0, 0, 0, 2, 1, 0.5]   # their expressions in 3-5
>>> x = (who[:, None] + how).reshape(-1, 6)
>>> persons = np.repeat(np.arange(20), 5)
>>> model = IdentityModel.train(x, persons, n_identity=3, n_expression=3)
>>> bool(np.abs(model.identity[:, 3:]).max() < 0.1), bool(np.abs(model.expression[:, :3]).max() < 0.1)
(True, True)
>>> mixed = model.transfer(x[0], x[7])                # person 0 with person 1's second expression
>>> bool(np.allclose(model.identity_coordinates(mixed), model.identity_coordinates(x[0])))
True
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ParameterError, ShapeError
from ..pca import PCA
from ..validation import as_count, as_fraction, as_samples

__all__ = ["IdentityModel", "EXPRESSION_RATIO"]

#: A within-person mode is an expression mode when the person means vary along it by less than this
#: share of the within-person variance. On IMM (model and bases on persons 01-30, test persons fitted;
#: benchmarks/identity_imm.py) rank-1 identification in shape coordinates was 0.66 / 0.68 / 0.68 at
#: 1.0 / 0.5 / 0.25 (24 / 21 / 18 expression modes of 37): a smaller basis leaves identity more room.
EXPRESSION_RATIO = 0.25


class IdentityModel:
    """Orthogonal identity and expression bases of a coordinate space.

    Attributes
    ----------
    mean : (D,) ndarray
    identity : (Ki, D) ndarray
        Orthonormal identity modes.
    identity_sigmas : (Ki,) ndarray
        Standard deviation of the person means along each.
    expression : (Ke, D) ndarray
        Orthonormal expression modes.
    expression_sigmas : (Ke,) ndarray
        Standard deviation of the within-person deviations along each.
    within_sigmas : (Ki,) ndarray
        Standard deviation of the within-person deviations along each identity mode (what
        :meth:`distance` weighs identity differences by).
    """

    def __init__(self, mean, identity, identity_sigmas, expression, expression_sigmas, within_sigmas):
        self.mean = np.asarray(mean, dtype=np.float64)
        self.identity = np.asarray(identity, dtype=np.float64)
        self.identity_sigmas = np.asarray(identity_sigmas, dtype=np.float64)
        self.expression = np.asarray(expression, dtype=np.float64)
        self.expression_sigmas = np.asarray(expression_sigmas, dtype=np.float64)
        self.within_sigmas = np.asarray(within_sigmas, dtype=np.float64)

    @classmethod
    def train(cls, coordinates: ArrayLike, persons, *, n_identity: int | None = None,
              n_expression: int | None = None, identity_variance: float = 0.98,
              expression_variance: float = 0.9) -> IdentityModel:
        """Learn the bases from coordinates of several images per person.

        Parameters
        ----------
        coordinates : (M, D) array_like
            One image per row.
        persons : sequence of M labels
            Who is in each image.
        n_identity : int, optional
            Identity modes to keep (overrides `identity_variance`).
        n_expression : int, optional
            Expression modes to keep; by default those (of the modes holding `expression_variance`
            of the within-person variance) along which images of one person vary more than the
            person means do.
        identity_variance, expression_variance : float
            Fractions of the between-person and within-person variance to keep.

        Raises
        ------
        ShapeError
            For coordinates that are not a finite ``(M, D)`` array, or persons of another length.
        ParameterError
            For a single person, or no person with two images: there is no between-person or no
            within-person variation to learn.
        """
        x = as_samples(coordinates, "coordinates")
        persons = list(persons.tolist() if isinstance(persons, np.ndarray) else persons)
        if len(persons) != len(x):
            raise ShapeError(f"persons: {len(persons)} labels for {len(x)} images")
        names, owner = np.unique(np.array(persons, dtype=object).astype(str), return_inverse=True)
        counts = np.bincount(owner)
        if len(names) < 2:
            raise ParameterError(f"persons: a single person ({names[0]!r}); identity needs several persons")
        if counts.max() < 2:
            raise ParameterError("persons: no person has two images; expression needs several images per person")
        n_identity = None if n_identity is None else as_count(n_identity, "n_identity", 1)
        n_expression = None if n_expression is None else as_count(n_expression, "n_expression", 1)
        identity_variance = as_fraction(identity_variance, "identity_variance")
        expression_variance = as_fraction(expression_variance, "expression_variance")
        means = np.zeros((len(names), x.shape[1]))
        np.add.at(means, owner, x)
        means /= counts[:, None]
        within = (x - means[owner])[counts[owner] > 1]
        # the deviations and their negatives: PCA centres its data, and these are deviations from 0
        expression = PCA.fit(np.vstack([within, -within]), variance=expression_variance,
                             name="within-person deviations")
        e = expression.components.astype(np.float64)
        between = means - means.mean(axis=0)
        if n_expression is None:        # the modes along which images of one person differ more than persons do
            ratio = np.var(between @ e.T, axis=0, ddof=1) / expression.variances
            n_expression = max(1, int(np.sum(ratio < EXPRESSION_RATIO)))
        e, expression_sigmas = e[:n_expression], expression.sigmas[:n_expression]
        between -= (between @ e.T) @ e
        identity = PCA.fit(between, n_modes=n_identity, variance=identity_variance,
                           name="person means (outside the expression basis)")
        ident = identity.components.astype(np.float64)
        ident -= (ident @ e.T) @ e                      # orthogonal to the expression to rounding, then
        q, r = np.linalg.qr(ident.T)                    # orthonormal again, each mode keeping its sign
        ident = (q * np.sign(np.diag(r))).T
        mean = x.mean(axis=0)
        sigmas = np.sqrt(np.maximum(np.var((means - mean) @ ident.T, axis=0, ddof=1), 1e-300))
        within_sigmas = np.sqrt(np.maximum(np.mean((within @ ident.T) ** 2, axis=0), 1e-12 * sigmas ** 2))
        return cls(mean, ident, sigmas, e, expression_sigmas, within_sigmas)

    @property
    def n_identity(self) -> int:
        return len(self.identity)

    @property
    def n_expression(self) -> int:
        return len(self.expression)

    def _check(self, x, name="coordinates"):
        try:
            x = np.asarray(x, dtype=np.float64)
        except (TypeError, ValueError):
            raise ShapeError(f"{name}: not numeric") from None
        if x.ndim not in (1, 2) or x.shape[-1] != self.mean.size or not np.all(np.isfinite(x)):
            raise ShapeError(f"{name}: expected finite rows of {self.mean.size} coordinates, got shape {x.shape}")
        return x

    def identity_coordinates(self, x: ArrayLike) -> np.ndarray:
        """Identity coordinates (sigma units) of one face ``(D,)`` or of rows ``(M, D)``."""
        return (self._check(x) - self.mean) @ self.identity.T / self.identity_sigmas

    def expression_coordinates(self, x: ArrayLike) -> np.ndarray:
        """Expression coordinates (sigma units) of one face ``(D,)`` or of rows ``(M, D)``."""
        return (self._check(x) - self.mean) @ self.expression.T / self.expression_sigmas

    def compose(self, alpha: ArrayLike = (), beta: ArrayLike = (), rest: ArrayLike | None = None) -> np.ndarray:
        """The coordinates of identity `alpha` with expression `beta` (missing trailing values 0), plus
        `rest` (the part of a face in neither basis, :meth:`rest`)."""
        alpha, beta = self._padded(alpha, self.identity_sigmas, "alpha"), self._padded(beta, self.expression_sigmas,
                                                                                     "beta")
        x = self.mean + (alpha * self.identity_sigmas) @ self.identity + (beta * self.expression_sigmas) @ self.expression
        return x if rest is None else x + self._check(rest, "rest")

    @staticmethod
    def _padded(v, sigmas, name):
        v = np.asarray(v, dtype=np.float64).ravel()
        if len(v) > len(sigmas) or not np.all(np.isfinite(v)):
            raise ShapeError(f"{name}: {len(v)} finite values expected at most {len(sigmas)}")
        return np.concatenate([v, np.zeros(len(sigmas) - len(v))])

    def rest(self, x: ArrayLike) -> np.ndarray:
        """The part of `x` in neither basis."""
        x = self._check(x)
        return x - self.compose(self.identity_coordinates(x), self.expression_coordinates(x))

    def transfer(self, identity_of: ArrayLike, expression_of: ArrayLike) -> np.ndarray:
        """The face `identity_of` with the expression of `expression_of` (its rest kept)."""
        who = self._check(identity_of, "identity_of")
        return self.compose(self.identity_coordinates(who), self.expression_coordinates(
            self._check(expression_of, "expression_of")), self.rest(who))

    def animate(self, identity_of: ArrayLike, expressions_of: ArrayLike) -> np.ndarray:
        """The face `identity_of` through the expressions of each row of `expressions_of` ``(K, D)``:
        ``(K, D)`` coordinates, one :meth:`transfer` each."""
        rows = np.atleast_2d(self._check(expressions_of, "expressions_of"))
        return np.array([self.transfer(identity_of, row) for row in rows])

    def distance(self, x1: ArrayLike, x2: ArrayLike) -> np.ndarray:
        """How far apart two faces (or rows of faces, broadcast) are in identity: the difference of
        their identity coordinates in units of the within-person spread along each mode."""
        a1, a2 = self.identity_coordinates(x1), self.identity_coordinates(x2)
        weight = self.identity_sigmas / self.within_sigmas
        return np.sqrt(np.sum(((a1 - a2) * weight) ** 2, axis=-1))
