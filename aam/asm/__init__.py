"""Active Shape Models: profile models along contour normals, searched coarse to fine.

- :mod:`.model`: :class:`ASM` (training, boxes, files) and :func:`load_asm`;
- :mod:`.profiles`: which landmarks have profiles and how they are read;
- :mod:`.pyramid`: the face cropped at the model's scale and its pyramid;
- :mod:`.search`: the profile search and shape fit (compiled), and
  :class:`ASMFitter`, the coarse-to-fine loop over hypotheses;
- :mod:`.profiles_loops`, :mod:`.search_loops`: the compiled loops of those two
  (Cython, built when the package is installed).
"""

from .model import ASM, load_asm
from .profiles import normalised_profiles, profile_rows, sample_profiles
from .search import DEFAULT_ASM_CRITERIA, FIRST_MODE_STARTS, ASMFitter

__all__ = ["ASM", "ASMFitter", "load_asm", "profile_rows", "normalised_profiles", "sample_profiles",
           "DEFAULT_ASM_CRITERIA", "FIRST_MODE_STARTS"]
