"""Image gradient orientations (Tzimiropoulos et al.): the direction of the gradient at every pixel.

The cosine and sine of the 3x3 Sobel gradient's direction (two channels).
They ignore gradient strength, so they are unchanged by lighting gain and
bias and much less sensitive to identity and background than intensities:
the classical choice that makes AAMs work on faces in the wild.
"""

from __future__ import annotations

from .igo_loops import gradient_orientations

__all__ = ["gradient_orientations"]
