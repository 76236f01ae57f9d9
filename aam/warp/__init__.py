"""The piecewise-affine warp between a model's reference frame and a shape in an image.

- :mod:`.piecewise_affine`: :class:`PiecewiseAffineWarp` (frame, mask,
  barycentric sampling, rendering, gradients, Jacobians);
- :mod:`.delaunay`: :func:`triangulate`, the triangles of a mean shape, and
  :func:`triangle_areas`, their signed areas;
- :mod:`.sampling`: the compiled loops that put the frame's pixels on a
  shape and read an image there;
- :mod:`.composition`: the composition of warps an inverse-compositional
  fit makes every iteration.
"""

from .composition import compose_warps, vertex_affine_csc, vertex_affine_map
from .delaunay import triangulate
from .piecewise_affine import PiecewiseAffineWarp
from .sampling import sample_texture, warp_maps

__all__ = ["PiecewiseAffineWarp", "triangulate", "warp_maps", "sample_texture", "vertex_affine_map",
           "vertex_affine_csc", "compose_warps"]
