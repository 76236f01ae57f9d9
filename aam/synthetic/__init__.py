"""Synthetic face-like images and videos whose 68 landmarks are known exactly.

A face is built in three steps, each a plain function:

1. geometry -- :func:`face_shape` turns an :class:`Identity` (the person:
   proportions, feature sizes, colours), an :class:`Expression` (mouth open,
   smile, brow raise, eye openness) and a :class:`Pose` (a similarity placing
   the face in the image) into a ``(68, 2)`` array in the iBUG / 300-W markup
   order (:data:`IBUG_68_GROUPS`);
2. rendering -- :func:`render_face` paints the face *from those landmark
   positions*: every contour (jaw, brows, eye lids, nose base, lips) is a
   smooth interpolating spline through its landmarks, filled with exact
   area coverage, then lightly blurred, so each landmark lies on the 50 %
   level of a smooth edge;
3. the scene -- a cluttered background, a linear lighting gradient and
   additive Gaussian noise, each of which can be switched off.

:func:`make_face`, :func:`make_dataset` and :func:`write_dataset` produce
still faces; :func:`make_video` and :func:`write_video` a talking, moving,
blinking face with a sudden jump and a run of frames without a face, for
tracking.  Every random choice comes from a seed or a
`numpy.random.Generator`, and a given seed always gives identical arrays.

Sizes are ``(width, height)`` as in ``cv2.resize``; images are BGR ``uint8``
``(height, width, 3)`` arrays; points are float64 ``(x, y)`` with pixel
centres on integers.  Coordinates are rounded to multiples of 2**-20 pixel so
that they survive a 1-based text file (``x + 1``) exactly.

Each step has its module: :mod:`~aam.synthetic.faces` (parameters, their
random draws, the landmarks), :mod:`~aam.synthetic.raster` (the
exact-coverage rasteriser), :mod:`~aam.synthetic.render` (painting and the
scene), :mod:`~aam.synthetic.dataset` (stills, on disk too) and
:mod:`~aam.synthetic.video`; :mod:`~aam.synthetic.arguments` holds the
argument checks they share.

Examples
--------
>>> from aam.synthetic import make_face
>>> image, points = make_face(0)
>>> image.shape, image.dtype, points.shape
((256, 256, 3), dtype('uint8'), (68, 2))
"""

from ..errors import SyntheticError
from .dataset import make_dataset, make_face, write_dataset
from .faces import (IBUG_68_GROUPS, Expression, Identity, Pose, face_shape, sample_expression, sample_identity,
                    sample_pose)
from .render import render_face
from .video import SyntheticVideo, make_video, write_video

__all__ = [
    "IBUG_68_GROUPS",
    "Identity",
    "Expression",
    "Pose",
    "SyntheticVideo",
    "SyntheticError",
    "sample_identity",
    "sample_expression",
    "sample_pose",
    "face_shape",
    "render_face",
    "make_face",
    "make_dataset",
    "write_dataset",
    "make_video",
    "write_video",
]
