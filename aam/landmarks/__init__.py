"""Landmark files and dataset folders.

Readers and writers for the three landmark formats met in face alignment,
and a loader that pairs every image of a folder with its landmark file.
Every reader returns a float64 ``(N, 2)`` array of ``(x, y)`` 0-based pixel
coordinates (pixel centres on integers, as OpenCV has them).

============  ==========================================================
format        what it is
============  ==========================================================
``.pts``      IBUG / 300-W / Cootes: ``version: 1``, ``n_points: N``,
              ``{``, N lines ``x y``, ``}``; 1-based in the file.
``.asf``      IMM / AAM-API: relative coordinates, one row per point with
              its path id, type and connectivity, then the host image.
``.ljson``    menpo's JSON landmarks (versions 1, 2 and 3): points stored
              as ``(y, x)``, 0-based.
============  ==========================================================

Contours -- the lines drawn through the points, which the models use for
display and profile normals -- are a list of ``(indices, closed)`` tuples:
``indices`` a tuple of point indices in order along the contour, ``closed``
a bool.

Every parse error is a `LandmarkFileError` naming the file and, where it
has one, the 1-based line.  `load_dataset` collects all problems of a folder
into one `DatasetError`.

Each concept lives in the file named after it: ``pts.py``, ``asf.py`` and
``ljson.py`` (one format each), ``contours.py``, ``dataset.py`` (folders,
and `read_landmarks` for a file of any format), and ``text.py`` (reading,
atomic writing and the exact decimal numbers the formats share).
"""

from .asf import AsfFile, read_asf, read_asf_file, write_asf
from .contours import IBUG68_CONTOURS, contours_to_edges, default_contours, validate_contours
from .dataset import IMAGE_EXTENSIONS, LANDMARK_EXTENSIONS, Dataset, load_dataset, read_landmarks
from .ljson import read_ljson, write_ljson
from .pts import read_pts, write_pts

__all__ = [
    "IBUG68_CONTOURS",
    "IMAGE_EXTENSIONS",
    "LANDMARK_EXTENSIONS",
    "AsfFile",
    "Dataset",
    "contours_to_edges",
    "default_contours",
    "load_dataset",
    "read_asf",
    "read_asf_file",
    "read_landmarks",
    "read_ljson",
    "read_pts",
    "validate_contours",
    "write_asf",
    "write_ljson",
    "write_pts",
]
