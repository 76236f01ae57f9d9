"""Moving in the model's space once a photo is fitted: render edits into the photo, morph between
faces, edit along modes and learnt attribute directions, factor identity from expression, recognise.

A fitted face is a point of the space: shape coordinates ``c``, texture coordinates ``b`` (both in
sigma units) and a pose (:meth:`aam.AAM.project`). Every operation here is a move of that point,
rendered back into the photograph.

| concept | where |
| --- | --- |
| warping a photo's own pixels from one shape to another (the face plus a ring that fades to identity) | ``render.py`` |
| fitted faces as points (``FacePoint``); the straight line between two | ``morph.py`` |
| an edited point rendered into its photo | ``edit.py`` |
| edits along a mode or a learnt attribute direction; direction files | ``directions.py`` |
| identity and expression bases from several images per person | ``identity.py`` |
| pictures of moves: morph strips, edits, mode sweeps | ``figures.py`` |
| comparing and identifying faces in identity coordinates | ``recognition.py`` |
"""

from .directions import Direction, learn_direction, load_direction, mode_direction, parse_mode_edit
from .edit import edit_photo
from .identity import IdentityModel
from .morph import FacePoint, face_point, into_canvas, morph_frames, morph_point, morph_points
from .recognition import compare, identify, rank1_rate
from .render import blend_texture_edit, face_ring, warp_face

__all__ = ["edit_photo", "warp_face", "face_ring", "blend_texture_edit", "FacePoint", "face_point", "morph_point",
           "morph_points", "morph_frames", "into_canvas", "Direction", "learn_direction", "load_direction", "mode_direction", "parse_mode_edit",
           "IdentityModel", "compare", "identify", "rank1_rate"]
