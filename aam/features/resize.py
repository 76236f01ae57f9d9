"""Area-averaging reductions of gray images, as ``cv2.INTER_AREA`` computes them (compiled).

A fit samples its model's frame from a view of the image brought to the
frame's resolution; reducing without averaging would alias. The integer
part of a reduction is an exact block average (:func:`block_average`), the
rest (less than 2x) an area resize of the smaller image
(:func:`area_resize`); both give OpenCV's values, 2-3x faster.
"""

from __future__ import annotations

from .resize_loops import area_resize, block_average, downscale_rows

__all__ = ["block_average", "area_resize", "downscale_rows"]
