"""Fitting AAMs by inverse-compositional image alignment.

- :mod:`.fitter`: :class:`Fitter`, an update rule precomputed on a model's
  levels, and the coarse-to-fine loop over a batch of starts;
- :mod:`.algorithms`: the update rules (project-out, simultaneous,
  alternating) and what they share on one level (:class:`LevelData`);
- :mod:`.hypotheses`: K fits running together on one level, and the
  compiled bookkeeping of their steps;
- :mod:`.project_out`: a single-start project-out fit in one compiled call;
- :mod:`.views`: what a fit reads of an image, level by level;
- :mod:`.criteria`: OpenCV-style termination;
- :mod:`.result`: :class:`FitResult`, what a fit returns;
- :mod:`.protocol`: what every landmark model (AAM, ASM) offers the tracker,
  the Facemark adapter and the command line.

``model.fit(image, box=...)`` is the entry point.
"""

from .algorithms import ALGORITHMS, Alternating, LevelData, ProjectOut, Simultaneous
from .criteria import DEFAULT_CRITERIA, parse_criteria
from .fitter import Fitter, fit, start_offsets
from .protocol import LandmarkFitter, LandmarkModel
from .result import FitResult

__all__ = ["ALGORITHMS", "Alternating", "LevelData", "ProjectOut", "Simultaneous", "DEFAULT_CRITERIA", "Fitter",
           "fit", "parse_criteria", "start_offsets", "FitResult", "LandmarkFitter", "LandmarkModel"]
