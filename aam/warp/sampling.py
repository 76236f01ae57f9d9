"""Where a reference frame's pixels land on a shape, and what they read there (compiled).

Pixel ``p`` of the frame lies in the triangle with corners ``vertices[p]``
at the barycentric ``weights[p]``; warped onto a shape it lands at the same
barycentric combination of that shape's corners. :func:`warp_maps` gives
those positions as ``cv2.remap`` maps (for :meth:`PiecewiseAffineWarp.sample
<aam.warp.PiecewiseAffineWarp.sample>`); :func:`sample_texture` computes them
and samples a feature image there in one pass, for the fitting loops.
"""

from __future__ import annotations

from .sampling_loops import sample_texture, warp_maps

__all__ = ["warp_maps", "sample_texture"]
