"""Inverse-compositional update rules for one level of an AAM.

All three solve, in the reference frame, for an increment ``delta`` of the
warp parameters ``[q; c]`` (4 similarity coordinates on the orthonormal
similarity basis, then the shape coordinates in sigma units), which the
fitter composes with the current warp as ``W <- W o W(delta)^-1``. With
``r = I(W(x)) - template`` and steepest-descent images ``SD = grad(T) dW/dp``
each solves the Gauss-Newton system, optionally with the shape prior
``sum c_k^2`` weighted by the residual noise variance ``sigma2``::

    (SD^T SD + sigma2 L) delta = SD^T r + sigma2 L c      L = diag(0,0,0,0,1,...,1)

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
"""

import numpy as np

from ..procrustes import _fit_similarity
from ..shape_model import similarity_basis

__all__ = ["LevelData", "ProjectOut", "Simultaneous", "Alternating", "ALGORITHMS"]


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
        modes = shape_model.modes[: self.n_shape] * (shape_model.sigmas[: self.n_shape, None, None] * ref_scale)
        self.basis = np.vstack([similarity_basis(s0), modes.reshape(self.n_shape, -1)])   # (n_p, 2N)
        self.n_params = len(self.basis)
        self.jacobian = warp.jacobian(self.basis)                                       # (P, 2, n_p)
        channels = int(np.prod(tex.texture_shape[1:])) if len(tex.texture_shape) > 1 else 1
        self.channels = channels
        P = warp.n_pixels
        self.template = tex.pca.mean.copy()                                            # (D,)
        self.A = tex.pca.components[: self.n_appearance].copy()                        # (m, D)
        self.tau = tex.sigmas[: self.n_appearance].copy()
        kept = np.sum(tex.pca.variances[: self.n_appearance])
        dim = tex.pca.mean.size
        self.noise_var = max((tex.pca.total_variance - kept) / max(dim - self.n_appearance, 1), 1e-12)
        # gradients of template and modes over the frame: (m+1, P, C, 2)
        textures = np.vstack([self.template[None], self.A]).reshape(-1, P, channels)
        self.gradients = np.stack([warp.gradient(t) for t in textures])
        # Matthews-Baker composition: inverse edge matrices of the reference triangles
        tri = warp.triangles
        e0 = np.stack([s0[tri[:, 1]] - s0[tri[:, 0]], s0[tri[:, 2]] - s0[tri[:, 0]]], axis=2)
        self.edge_inv = np.linalg.inv(e0)                                               # (T, 2, 2)
        n = warp.n_points
        counts = np.bincount(tri.ravel(), minlength=n).astype(float)
        avg = np.zeros((n, len(tri)))
        for k in range(3):
            avg[tri[:, k], np.arange(len(tri))] += 1.0
        self.vertex_average = avg / np.maximum(counts, 1)[:, None]                      # (N, T)
        self.prior = np.zeros(self.n_params)
        self.prior[4:] = 1.0
        # shape projection (model frame)
        self.mean = shape_model.mean
        self.modes = shape_model.modes[: self.n_shape].reshape(self.n_shape, -1)
        self.sigmas = shape_model.sigmas[: self.n_shape]

    def steepest_descent(self, gradient):
        """``(D, n_p)`` steepest-descent images of a ``(P, C, 2)`` gradient."""
        sd = np.einsum("pcd,pdk->pck", gradient, self.jacobian)
        return sd.reshape(-1, self.n_params)

    # -- geometry ---------------------------------------------------------
    def compose(self, shape, delta):
        """Shape of ``W(shape) o W(delta)^-1`` (Matthews & Baker's vertex rule):
        the reference vertices moved by ``-basis delta``, mapped through the
        current warp with each vertex's average of its triangles' affines."""
        tri = self.warp.triangles
        e = np.stack([shape[tri[:, 1]] - shape[tri[:, 0]], shape[tri[:, 2]] - shape[tri[:, 0]]], axis=2)
        affine = e @ self.edge_inv                                                       # (T, 2, 2)
        vertex_affine = (self.vertex_average @ affine.reshape(len(tri), 4)).reshape(-1, 2, 2)
        step = (delta @ self.basis).reshape(-1, 2)
        return shape - np.einsum("nij,nj->ni", vertex_affine, step)

    def project_shape(self, shape, c):
        """Model coordinates ``(c, pose)`` nearest to `shape`, warm-started at `c`."""
        for _ in range(2):
            inst = self.mean + ((c * self.sigmas) @ self.modes).reshape(-1, 2)
            pose = _fit_similarity(inst, shape)
            a, b, tx, ty = pose
            d = a * a + b * b
            x, y = shape[:, 0] - tx, shape[:, 1] - ty
            local = np.stack([(a * x + b * y) / d, (-b * x + a * y) / d], axis=1)
            c = (self.modes @ (local.ravel() - self.mean.ravel())) / self.sigmas
        inst = self.mean + ((c * self.sigmas) @ self.modes).reshape(-1, 2)
        pose = _fit_similarity(inst, shape)
        return c, pose

    def shape_of(self, c, pose):
        a, b, tx, ty = pose
        inst = self.mean + ((c * self.sigmas) @ self.modes).reshape(-1, 2)
        return np.stack([a * inst[:, 0] - b * inst[:, 1] + tx, b * inst[:, 0] + a * inst[:, 1] + ty], axis=1)


class ProjectOut:
    """Project-out inverse compositional (Matthews & Baker 2004)."""

    name = "poic"

    def __init__(self, data, prior=True):
        self.d = data
        sd = data.steepest_descent(data.gradients[0])
        sd -= data.A.T @ (data.A @ sd)
        hessian = sd.T @ sd
        weight = data.noise_var * data.prior if prior else np.zeros(data.n_params)
        inv = np.linalg.inv(hessian + np.diag(weight))
        self.update = inv @ sd.T                                   # (n_p, D)
        self.pull = (inv * weight)[:, 4:]                          # (n_p, K): prior pull towards c = 0

    def start(self, texture):
        return None

    def step(self, texture, c, state):
        e = texture - self.d.template
        delta = self.update @ e + self.pull @ c
        r = e - self.d.A.T @ (self.d.A @ e)
        return delta, float(np.sqrt(np.mean(r * r))), state

    def appearance(self, texture, state):
        return self.d.A @ (texture - self.d.template)


class _AppearanceAware:
    """Shared precomputation of the simultaneous and alternating rules."""

    def __init__(self, data, prior=True):
        self.d = data
        m, n_p = data.n_appearance, data.n_params
        sds = np.stack([data.steepest_descent(g) for g in data.gradients], axis=1)   # (D, m+1, n_p)
        flat = sds.reshape(sds.shape[0], -1)
        self.gram = (flat.T @ flat).reshape(m + 1, n_p, m + 1, n_p)                   # G_ij
        self.cross = (data.A @ flat).reshape(m, m + 1, n_p)                           # C_i = A SD_i
        self.grad_modes = data.gradients[1:]                                          # (m, P, C, 2)
        self.shape_weight = data.noise_var * data.prior if prior else np.zeros(n_p)
        self.app_weight = data.noise_var / data.tau ** 2 if prior else np.zeros(m)   # on raw b
        self.app_scale = 1.0 / (1.0 + self.app_weight)

    def _systems(self, b, r):
        """``SD^T SD``, ``A SD`` and ``SD^T r`` at appearance `b`."""
        beta = np.concatenate([[1.0], b])
        g = np.tensordot(beta, self.gram, axes=(0, 0))             # (n_p, m+1, n_p)
        sdtsd = np.tensordot(g, beta, axes=(1, 0))                 # (n_p, n_p)
        asd = np.tensordot(self.cross, beta, axes=(1, 0))          # (m, n_p)
        grad = self.d.gradients[0] + np.tensordot(b, self.grad_modes, axes=(0, 0))   # (P, C, 2)
        weighted = (grad * r.reshape(-1, self.d.channels, 1)).sum(axis=1)           # (P, 2)
        sdtr = np.einsum("pd,pdk->k", weighted, self.d.jacobian)
        return sdtsd, asd, sdtr

    def appearance(self, texture, state):
        return self.app_scale * (self.d.A @ (texture - self.d.template))


class Alternating(_AppearanceAware):
    """Alternating inverse compositional: appearance in closed form, then shape."""

    name = "aic"

    def start(self, texture):
        return None

    def step(self, texture, c, state):
        d = self.d
        e = texture - d.template
        ae = d.A @ e
        b = self.app_scale * ae
        r = e - d.A.T @ b
        sdtsd, asd, sdtr = self._systems(b, r)
        ar = ae - b                                                # A r, as A A^T = I
        hessian = sdtsd - asd.T @ asd + np.diag(self.shape_weight)
        rhs = sdtr - asd.T @ ar
        rhs[4:] += self.shape_weight[4:] * c
        delta = np.linalg.solve(hessian, rhs)
        return delta, float(np.sqrt(np.mean(r * r))), b


class Simultaneous(_AppearanceAware):
    """Simultaneous inverse compositional, appearance eliminated by Schur complement."""

    name = "sic"

    def start(self, texture):
        return self.app_scale * (self.d.A @ (texture - self.d.template))

    def step(self, texture, c, b):
        d = self.d
        e = texture - d.template
        ae = d.A @ e
        r = e - d.A.T @ b
        ar = ae - b
        sdtsd, asd, sdtr = self._systems(b, r)
        w = self.app_weight
        g = ar - w * b                                             # appearance gradient (raw units)
        ms = self.app_scale[:, None]
        hessian = sdtsd + np.diag(self.shape_weight) - asd.T @ (ms * asd)
        rhs = sdtr - asd.T @ (self.app_scale * g)
        rhs[4:] += self.shape_weight[4:] * c
        delta = np.linalg.solve(hessian, rhs)
        b = b + self.app_scale * (g - asd @ delta)
        return delta, float(np.sqrt(np.mean(r * r))), b

    def appearance(self, texture, state):
        return state


ALGORITHMS = {"poic": ProjectOut, "sic": Simultaneous, "aic": Alternating}
