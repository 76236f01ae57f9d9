"""Per-point confidence of a fit: how well the image around each landmark matches the appearance model.

The texture under the fitted shape is sampled on the tracker's level of the
AAM, photometrically normalised, and its best reconstruction by the
appearance modes subtracted; each landmark gets the RMS of that residual
over the frame pixels of its triangles, weighted by the squared barycentric
weight of the landmark (so the pixels nearest it count most). A point behind
a hand or on the background shows a residual like that of a texture the
model does not know. The confidence maps each point's residual linearly
from its typical value on good fits (1) to the value on unrelated textures
(0); :func:`~aam.tracking.calibrate_tracking` measures both per point on
training images (``point_typical``, ``point_unrelated``), else they come
from the model's texture statistics (:meth:`aam.fitting.Fitter.residual_range`).

Examples
--------
>>> images, shapes = aam.synthetic.make_dataset(12, seed=1, image_size=(128, 128))
>>> model = aam.AAM.train(images, shapes, detector=False, start_regression={"n_samples": 2})
>>> scorer = PointConfidence(model.fitter(method="poic"))
>>> conf = scorer(images[0], shapes[0])
>>> conf.shape, bool(conf.min() >= 0.0 and conf.max() <= 1.0)
((68,), True)
>>> bool(scorer(images[0], shapes[0] + 25.0).mean() < conf.mean())        # off the face: lower
True
"""

from __future__ import annotations

import numpy as np

from ..errors import FitError, ParameterError, ShapeError
from ..fitting.views import fit_region, level_view
from ..texture_model import normalise_textures

__all__ = ["PointConfidence"]


class PointConfidence:
    """Per-point residuals and confidences of shapes on images, at an AAM fitter's finest level.

    Parameters
    ----------
    fitter : aam.fitting.Fitter
        Whose finest level (frame, template, appearance modes) is used.
    typical, unrelated : float or (N,) array_like, optional
        Per-point residual of a good fit (confidence 1) and of an unrelated
        texture (confidence 0). Default: the fitter's :meth:`residual_range`.
    """

    def __init__(self, fitter, typical=None, unrelated=None):
        self.fitter = fitter
        self.d = d = fitter.algorithms[-1].d
        self.ref_scale = fitter.reference_scales[-1]
        self.features = fitter.model.features
        self.n_points = fitter.model.n_points
        warp = d.warp
        # each pixel's three vertices and their squared barycentric weights
        self._vertices = warp.pixel_vertices.ravel()
        self._weights = (warp.barycentric ** 2).ravel()
        totals = np.bincount(self._vertices, self._weights, minlength=self.n_points)
        self._totals = np.where(totals > 0, totals, np.nan)
        good, bad = fitter.residual_range()
        self.set_levels(good if typical is None else typical, bad if unrelated is None else unrelated)

    def set_levels(self, typical, unrelated) -> None:
        """Set the per-point residuals of confidence 1 and 0 (scalars or (N,) arrays)."""
        t = np.broadcast_to(np.asarray(typical, dtype=np.float64), (self.n_points,)).copy()
        u = np.broadcast_to(np.asarray(unrelated, dtype=np.float64), (self.n_points,)).copy()
        if not (np.isfinite(t).all() and np.isfinite(u).all()):
            raise ParameterError("point confidence levels: expected finite numbers")
        self.typical, self.unrelated = t, np.maximum(u, t + 1e-6)

    def residuals(self, image: np.ndarray, shape: np.ndarray) -> np.ndarray:
        """``(N,)`` local RMS appearance residual around each point of `shape` (image coordinates).

        Raises
        ------
        FitError
            When the shape lies off the image (nothing to sample).
        """
        shape = np.asarray(shape, dtype=np.float64)
        if shape.shape != (self.n_points, 2) or not np.isfinite(shape).all():
            raise ShapeError(f"shape: expected ({self.n_points}, 2) finite points")
        d = self.d
        try:
            gray, origin, block = fit_region(image, shape, self.ref_scale, d.mean)
        except Exception as exc:                     # an off-image shape: nothing to read
            raise FitError(f"shape: cannot be sampled on the image ({exc})") from None
        feat, offset, f = level_view(gray, shape, self.ref_scale, d.mean, self.features, origin, block)
        s = (shape - offset + 0.5) * f - 0.5
        tex = normalise_textures(d.warp.sample_shapes(feat, s[None]))[0]
        r = tex - d.template
        r -= (d.A @ r) @ d.A                         # what the appearance modes cannot explain
        per_pixel = np.mean((r * r).reshape(d.warp.n_pixels, -1), axis=1)
        sums = np.bincount(self._vertices, self._weights * np.repeat(per_pixel, 3), minlength=self.n_points)
        return np.sqrt(sums / self._totals)

    def confidence(self, residuals: np.ndarray) -> np.ndarray:
        """Per-point residuals (:meth:`residuals`) as confidences in [0, 1]."""
        return np.clip((self.unrelated - residuals) / (self.unrelated - self.typical), 0.0, 1.0)

    def __call__(self, image: np.ndarray, shape: np.ndarray) -> np.ndarray:
        """``(N,)`` confidence of each point of `shape` on `image`: 1 as on a good fit, 0 as on background."""
        return self.confidence(self.residuals(image, shape))
