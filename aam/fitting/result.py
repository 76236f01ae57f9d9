"""What a fit returns: everything a user wants to inspect afterwards.

Examples
--------
>>> data = aam.load_dataset("data/synthetic/train")
>>> model = aam.AAM.train(data.images[:20], data.shapes[:20], detector=False,
...                       start_regression={"n_samples": 2})
>>> image, truth = data[0]
>>> result = model.fit(image, box=aam.evaluation.bounding_box(truth))
>>> result.points.shape, result.status in ("converged", "max_iter", "diverged")
((68, 2), True)
>>> bool(result.error(truth) < result.initial_error(truth))          # the fit moved closer
True
>>> len(result.history) == 1 + int(result.regressed) + result.n_iterations
True
>>> result.as_facemark().shape, result.as_facemark().dtype
((1, 68, 2), dtype('float32'))
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from ..evaluation import normalised_error

__all__ = ["FitResult"]


@dataclass
class FitResult:
    """Outcome of fitting a model to one image.

    Attributes
    ----------
    points : (N, 2) ndarray
        Final landmarks, image coordinates.
    initial_points : (N, 2) ndarray
        Where the fit started.
    history : list of (N, 2) ndarray
        The start, then the start after the start regression (when
        `regressed`), then the landmarks after every iteration. A level's
        last entry is where it ended: its lowest-cost point, which a last
        step that raised the cost gives back.
    costs : ndarray
        RMS residual of the normalised texture at each iteration.
    params : dict
        ``shape`` (sigma units), ``appearance`` (sigma units, finest level,
        where the method estimates it) and ``pose`` ``(a, b, tx, ty)``.
    n_iter : list of int
        Iterations run at each level, coarse to fine.
    converged : bool
        The last level stopped because points moved less than ``eps``.
    status : str
        ``"converged"``, ``"max_iter"`` or ``"diverged"``.
    time_ms : float
    mahalanobis : float
        Shape Mahalanobis distance ``sqrt(sum c**2)``.
    residual : float
        RMS texture residual after the appearance model's best fit at the
        final shape (finest level): large when the image there is unlike
        the model.
    method : str
    regressed : bool
        The start regression moved the start before the first iteration.
    """

    points: np.ndarray
    initial_points: np.ndarray
    history: list[np.ndarray] = field(repr=False)
    costs: np.ndarray = field(repr=False)
    params: dict = field(repr=False)
    n_iter: list[int]
    converged: bool
    status: str
    time_ms: float
    mahalanobis: float
    residual: float
    method: str
    regressed: bool = False

    def error(self, ground_truth: ArrayLike) -> float:
        """Normalised point error against `ground_truth` (see :mod:`aam.evaluation`)."""
        return normalised_error(self.points, ground_truth)

    def initial_error(self, ground_truth: ArrayLike) -> float:
        """Normalised point error of the starting shape."""
        return normalised_error(self.initial_points, ground_truth)

    @property
    def n_iterations(self) -> int:
        """Iterations run over all levels."""
        return int(sum(self.n_iter))

    def as_facemark(self) -> np.ndarray:
        """The points as ``cv2.face.Facemark.fit`` gives them: ``(1, N, 2)`` float32."""
        return np.asarray(self.points, dtype=np.float32)[None]
