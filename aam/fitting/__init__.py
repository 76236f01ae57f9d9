"""Fitting AAMs by inverse-compositional image alignment.

``model.fit(image, box=...)`` is the entry point; see :mod:`.algorithms` for
the update rules and :class:`FitResult` for what a fit returns.
"""

from .algorithms import ALGORITHMS, Alternating, LevelData, ProjectOut, Simultaneous
from .fitter import DEFAULT_CRITERIA, fit, parse_criteria
from .result import FitResult

__all__ = ["ALGORITHMS", "Alternating", "LevelData", "ProjectOut", "Simultaneous",
           "DEFAULT_CRITERIA", "fit", "parse_criteria", "FitResult"]
