"""Inverse-compositional update rules for one level of an AAM.

All three solve, in the reference frame, for an increment ``delta`` of the
warp parameters ``[q; c]`` (4 similarity coordinates on the orthonormal
similarity basis, then the shape coordinates in sigma units), which the
fitter composes with the current warp as ``W <- W o W(delta)^-1``. With
``r = I(W(x)) - template`` and steepest-descent images ``SD = grad(T) dW/dp``
each solves the Gauss-Newton system, optionally with the shape prior
``sum c_k^2`` weighted by the residual noise variance ``sigma2`` times a factor
``w`` (``prior_weight``)::

    (SD^T SD + w sigma2 L) delta = SD^T r + w sigma2 L c      L = diag(0,0,0,0,1,...,1)

``sigma2``, the variance per texture value the kept appearance modes leave
unexplained in the training textures, is what a training face's texture
misses; a face the model never saw misses more, and its residual's values
are not independent, so the weight that fits best on held-out faces is
larger: 12 by default (:data:`aam.fitting.fitter.DEFAULT_PRIOR_WEIGHT`).

- :class:`ProjectOut` (Matthews & Baker 2004): the appearance variation is
  projected out of ``SD``; template, Hessian and update matrix are fixed, so
  an iteration is one warp, one residual and one matrix-vector product.
- :class:`Simultaneous` (Gross, Matthews & Baker 2005): shape and appearance
  increments solved together; the appearance block is eliminated by its
  Schur complement, so only a ``len(delta)``-sized system is solved.
- :class:`Alternating` (Papandreou & Maragos 2008; Tzimiropoulos & Pantic
  2013): appearance in closed form for the current shape, then a project-out
  shape step with the template of that appearance.

The appearance-aware rules need ``SD(b)^T SD(b)`` and ``A SD(b)`` for the
current appearance ``b``; ``SD(b) = sum_i beta_i SD_i`` with ``beta = [1, b]``
is linear in ``b``, so both are contractions of tensors precomputed once
(``G_ij = SD_i^T SD_j``, ``C_i = A SD_i``) and no pixel-sized matrix is
formed during fitting.

Every rule works on a batch of K hypotheses at once (textures ``(K, D)``,
shape coordinates ``(K, n)``), so a multi-start search costs one call per
iteration rather than one per start.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..shape_model import project_shapes, shapes_of, similarity_basis
from ..warp.composition import compose_warps, vertex_affine_csc, vertex_affine_map
from .algorithms_loops import channel_products, row_rms, schur_steps

__all__ = ["LevelData", "StepGeometry", "ProjectOut", "Simultaneous", "Alternating", "ALGORITHMS", "rms",
           "channel_products", "row_rms", "schur_steps"]


class StepGeometry(NamedTuple):
    """What the compiled step needs to compose a warp and project it on the level's shape modes."""

    basis: np.ndarray            # (n_p, 2N): similarity then shape increments, in frame pixels
    affine_ptr: np.ndarray       # the vertex affine map (aam.warp.composition), column-compressed
    affine_rows: np.ndarray
    affine_values: np.ndarray
    mean_flat: np.ndarray        # (2N,) the shape model's mean
    scaled_modes: np.ndarray     # (n, 2N) c -> offsets
    unscaled_modes: np.ndarray   # (2N, n) offsets -> c


class LevelData:
    """What the update rules share on one level: frame, bases, gradients.

    Parameters
    ----------
    level : aam.model.AAMLevel
    shape_model : aam.ShapeModel
    n_shape : int
        Shape modes used in fitting.
    n_appearance : int
        Appearance modes used in fitting.
    """

    def __init__(self, level, shape_model, n_shape, n_appearance):
        warp = level.warp
        tex = level.texture
        self.warp = warp
        self.n_shape = int(n_shape)
        self.n_appearance = int(n_appearance)
        s0 = warp.reference_shape
        ref_scale = level.reference_scale
        self.ref_scale = ref_scale
        modes = shape_model.modes[: self.n_shape] * (shape_model.sigmas[: self.n_shape, None, None] * ref_scale)
        basis = np.vstack([similarity_basis(s0), modes.reshape(self.n_shape, -1)])
        self.basis = np.ascontiguousarray(basis)                                       # (n_p, 2N)
        self.n_params = len(self.basis)
        self.jacobian = warp.jacobian(self.basis)                                       # (P, 2, n_p)
        self.channels = int(np.prod(tex.texture_shape[1:])) if len(tex.texture_shape) > 1 else 1
        P = warp.n_pixels
        # pixel-sized arrays are float32: fitting is bound by memory traffic
        self.template = tex.pca.mean.astype(np.float32)                                # (D,)
        self.A = tex.pca.components[: self.n_appearance].astype(np.float32)            # (m, D)
        self.tau = tex.sigmas[: self.n_appearance].copy()
        kept = np.sum(tex.pca.variances[: self.n_appearance])
        dim = tex.pca.mean.size
        self.noise_var = max((tex.pca.total_variance - kept) / max(dim - self.n_appearance, 1), 1e-12)
        # gradients of template and modes over the frame: (m+1, P, C, 2)
        textures = np.vstack([tex.pca.mean[None], tex.pca.components[: self.n_appearance]])
        per_pixel = textures.reshape(-1, P, self.channels).transpose(1, 0, 2).reshape(P, -1)   # all at once
        self.gradients = np.ascontiguousarray(
            warp.gradient(per_pixel).reshape(P, -1, self.channels, 2).transpose(1, 0, 2, 3))
        # Matthews-Baker composition: every vertex's average of its triangles'
        # affine maps is linear in the shape, so it is one precomputed matrix
        self.vertex_affine_map = vertex_affine_map(s0, warp.triangles)                 # (2N, 4N)
        vertex_affine = vertex_affine_csc(self.vertex_affine_map)                      # ~5% non-zero
        self.prior = np.zeros(self.n_params)
        self.prior[4:] = 1.0
        # shape projection (model frame)
        self.mean = shape_model.mean
        self.mean_flat = np.ascontiguousarray(self.mean.ravel(), dtype=np.float64)
        self.modes = shape_model.modes[: self.n_shape].reshape(self.n_shape, -1)
        self.sigmas = shape_model.sigmas[: self.n_shape]
        self.scaled_modes = np.ascontiguousarray(self.modes * self.sigmas[:, None])     # c -> offsets
        self.unscaled_modes = np.ascontiguousarray((self.modes / self.sigmas[:, None]).T)   # offsets -> c
        # what the compiled step rule needs to compose and project (aam.fitting.hypotheses)
        self.geometry = StepGeometry(self.basis, *vertex_affine, self.mean_flat, self.scaled_modes,
                                     self.unscaled_modes)

    def steepest_descent(self, gradient: np.ndarray) -> np.ndarray:
        """``(D, n_p)`` steepest-descent images of a ``(P, C, 2)`` gradient."""
        sd = np.einsum("pcd,pdk->pck", gradient, self.jacobian)
        return sd.reshape(-1, self.n_params)

    # -- geometry (batched: shapes (K, N, 2)) -----------------------------
    def compose(self, shapes: np.ndarray, delta: np.ndarray) -> np.ndarray:
        """Shapes of ``W(shape) o W(delta)^-1`` (Matthews & Baker's vertex rule):
        the reference vertices moved by ``-basis delta``, mapped through each
        current warp with every vertex's average of its triangles' affines."""
        shapes = np.ascontiguousarray(shapes, dtype=np.float64)
        out = np.empty_like(shapes)
        g = self.geometry
        compose_warps(shapes, np.ascontiguousarray(delta, dtype=np.float64), g.basis, g.affine_ptr, g.affine_rows,
                      g.affine_values, out)
        return out

    def project_shape(self, shapes: np.ndarray, c: np.ndarray, n_iter: int = 2) -> tuple[np.ndarray, np.ndarray]:
        """Model coordinates ``(c, pose)`` nearest to each of `shapes`, warm-started at `c`.

        The mean is centred and the modes are orthogonal to translation, so
        every instance is centred and the pose is a closed-form least-squares
        similarity; two alternations of pose and shape suffice because the
        modes are also orthogonal to scale and rotation at the mean.

        Returns
        -------
        c : (K, n) ndarray
        pose : (K, 4) ndarray
        """
        c = np.ascontiguousarray(_fit_length(c, self.n_shape), dtype=np.float64)
        shapes = np.ascontiguousarray(shapes, dtype=np.float64)
        c_out, pose = np.empty_like(c), np.empty((len(shapes), 4))
        project_shapes(shapes, c, self.mean_flat, self.scaled_modes, self.unscaled_modes, n_iter,
                                c_out, pose)
        return c_out, pose

    def shape_of(self, c: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """The shapes ``(K, N, 2)`` with coordinates `c` under `pose`."""
        out = np.empty((len(c), len(self.mean), 2))
        shapes_of(np.ascontiguousarray(c, dtype=np.float64), np.ascontiguousarray(pose, dtype=np.float64),
                           self.mean_flat, self.scaled_modes, out)
        return out


def _fit_length(c, n):
    """`c` ``(K, n')`` truncated or zero-padded to ``(K, n)``: levels may use different mode counts."""
    c = np.atleast_2d(c)
    if c.shape[1] == n:
        return c
    out = np.zeros((len(c), n))
    k = min(n, c.shape[1])
    out[:, :k] = c[:, :k]
    return out


def rms(r: np.ndarray) -> np.ndarray:
    """Root mean square of each row of `r` (K, D) (:func:`row_rms`, float64 sums)."""
    out = np.empty(len(r))
    row_rms(np.ascontiguousarray(r), out)
    return out


class ProjectOut:
    """Project-out inverse compositional (Matthews & Baker 2004)."""

    name = "poic"

    def __init__(self, data, prior=True, prior_weight=1.0):
        self.d = data
        sd = data.steepest_descent(data.gradients[0])
        a = data.A.astype(np.float64)
        sd -= a.T @ (a @ sd)
        hessian = sd.T @ sd
        weight = prior_weight * data.noise_var * data.prior if prior else np.zeros(data.n_params)
        inv = np.linalg.inv(hessian + np.diag(weight))
        # one product gives the update and the appearance projection (for the cost)
        self.update_and_appearance = np.vstack([inv @ sd.T, data.A]).astype(np.float32)   # (n_p + m, D)
        self.pull = (inv * weight)[:, 4:]                                    # prior pull towards c = 0

    def start(self, textures: np.ndarray) -> np.ndarray | None:
        """The rule's state for K starting textures (None: a stateless rule)."""
        return None

    def step(self, textures: np.ndarray, c: np.ndarray, state: np.ndarray | None):
        n_p = self.d.n_params
        e = textures - self.d.template
        out = e @ self.update_and_appearance.T
        delta = out[:, :n_p] + c @ self.pull.T
        ae = out[:, n_p:]
        cost = np.sqrt(np.maximum(rms(e) ** 2 - np.sum(ae * ae, axis=1, dtype=np.float64) / e.shape[1], 0))
        return delta.astype(np.float64), cost, state

    def appearance(self, textures: np.ndarray, state: np.ndarray | None) -> np.ndarray:
        return ((textures - self.d.template) @ self.d.A.T).astype(np.float64)


class _AppearanceAware:
    """Shared precomputation of the simultaneous and alternating rules."""

    def __init__(self, data, prior=True, prior_weight=1.0):
        self.d = data
        m, n_p = data.n_appearance, data.n_params
        # steepest-descent images of the template and every mode at once: per pixel and channel,
        # (m+1, 2) gradients times the (2, n_p) Jacobian (the same sums as steepest_descent's)
        # (in float32, as the gram is kept: half the time of the largest product of building a fitter)
        grads = np.ascontiguousarray(data.gradients.transpose(1, 2, 0, 3), dtype=np.float32)  # (P, C, m+1, 2)
        sds = np.matmul(grads, data.jacobian[:, None].astype(np.float32))              # (P, C, m+1, n_p)
        flat = sds.reshape(-1, (m + 1) * n_p)                                          # (D, (m+1) n_p)
        gram = (flat.T @ flat).reshape(m + 1, n_p, m + 1, n_p).transpose(0, 2, 1, 3)  # G_ij[a, b]
        # SD^T SD = sum_ij beta_i beta_j G_ij and G_ji = G_ij^T: only the pairs i <= j (their sum
        # G_ij + G_ij^T, symmetric) and its upper triangle a <= b are needed; the packed matrix is
        # about a quarter of the full one (1326 x 190 for 50 modes and 19 parameters), fits in
        # cache, and its product is the largest of an iteration (5x faster measured at K = 1)
        self._pairs = np.triu_indices(m + 1)
        self._upper = np.triu_indices(n_p)
        pair_sums = gram + gram.transpose(1, 0, 2, 3)
        i, j = self._pairs
        packed = pair_sums[i, j][:, self._upper[0], self._upper[1]]
        packed[i == j] *= 0.5
        self.gram = np.ascontiguousarray(packed, dtype=np.float32)        # (pairs, upper triangle)
        cross = (data.A.astype(np.float32) @ flat).astype(np.float64)
        self.cross = cross.reshape(m, m + 1, n_p).transpose(1, 0, 2).reshape(m + 1, m * n_p)
        P = data.warp.n_pixels
        self.grad_template = data.gradients[0].reshape(1, -1).astype(np.float32)      # (1, P*C*2)
        self.grad_modes = data.gradients[1:].reshape(m, -1).astype(np.float32)        # (m, P*C*2)
        self.jacobian = data.jacobian.reshape(P * 2, n_p).astype(np.float32)
        self.shape_weight = prior_weight * data.noise_var * data.prior if prior else np.zeros(n_p)
        self.app_weight = data.noise_var / data.tau ** 2 if prior else np.zeros(m)   # on raw b
        self.app_scale = 1.0 / (1.0 + self.app_weight)
        self._unit_weights = np.ones(m)

    def _systems(self, b, r):
        """``SD^T SD`` (K, n_p, n_p), ``A SD`` (K, m, n_p) and ``SD^T r`` (K, n_p) at appearances `b`."""
        d = self.d
        k, m, n_p = len(b), d.n_appearance, d.n_params
        beta = np.hstack([np.ones((k, 1)), b])                                        # (K, m+1)
        beta32 = beta.astype(np.float32)
        i, j = self._pairs
        upper = (beta32[:, i] * beta32[:, j]) @ self.gram                            # (K, n_p (n_p+1) / 2)
        sdtsd = np.empty((k, n_p, n_p))
        sdtsd[:, self._upper[0], self._upper[1]] = upper
        sdtsd[:, self._upper[1], self._upper[0]] = upper
        asd = (beta @ self.cross).reshape(k, m, n_p)
        grad = self.grad_template + beta32[:, 1:] @ self.grad_modes                    # (K, P*C*2)
        weighted = np.empty((k, 2 * d.warp.n_pixels), np.float32)                     # (K, P*2)
        channel_products(grad, np.ascontiguousarray(r, dtype=np.float32), weighted)
        sdtr = (weighted @ self.jacobian).astype(np.float64)
        return sdtsd, asd, sdtr

    def _solve(self, sdtsd, asd, weights, vector, c, sdtr):
        """The shape step of the Schur-complement system (see :func:`schur_steps`)."""
        delta = np.empty_like(sdtr)
        schur_steps(sdtsd, np.ascontiguousarray(asd), weights, np.ascontiguousarray(vector),
                             self.shape_weight, np.ascontiguousarray(c, dtype=np.float64), sdtr, delta)
        return delta

    def appearance(self, textures: np.ndarray, state: np.ndarray | None) -> np.ndarray:
        return self.app_scale * ((textures - self.d.template) @ self.d.A.T).astype(np.float64)


class Alternating(_AppearanceAware):
    """Alternating inverse compositional: appearance in closed form, then shape."""

    name = "aic"

    def start(self, textures: np.ndarray) -> np.ndarray | None:
        """The rule's state for K starting textures (None: a stateless rule)."""
        return None

    def step(self, textures: np.ndarray, c: np.ndarray, state: np.ndarray | None):
        d = self.d
        e = textures - d.template
        ae = (e @ d.A.T).astype(np.float64)
        b = self.app_scale * ae
        r = e - b.astype(np.float32) @ d.A
        sdtsd, asd, sdtr = self._systems(b, r)
        ar = ae - b                                                # A r, as A A^T = I
        delta = self._solve(sdtsd, asd, self._unit_weights, ar, c, sdtr)
        return delta, rms(r), b


class Simultaneous(_AppearanceAware):
    """Simultaneous inverse compositional, appearance eliminated by Schur complement."""

    name = "sic"

    def start(self, textures: np.ndarray) -> np.ndarray:
        """The appearance coordinates of the starting textures: the rule's state."""
        return self.appearance(textures, None)

    def step(self, textures: np.ndarray, c: np.ndarray, b: np.ndarray):
        d = self.d
        e = textures - d.template
        ae = (e @ d.A.T).astype(np.float64)
        r = e - b.astype(np.float32) @ d.A
        ar = ae - b
        sdtsd, asd, sdtr = self._systems(b, r)
        g = ar - self.app_weight * b                               # appearance gradient (raw units)
        delta = self._solve(sdtsd, asd, self.app_scale, g, c, sdtr)
        b = b + self.app_scale * (g - (asd @ delta[..., None])[..., 0])
        return delta, rms(r), b

    def appearance(self, textures: np.ndarray, state: np.ndarray | None) -> np.ndarray:
        return state if state is not None else super().appearance(textures, None)


ALGORITHMS = {"poic": ProjectOut, "sic": Simultaneous, "aic": Alternating}
