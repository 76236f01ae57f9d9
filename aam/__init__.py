"""aam: classical 2-D Active Shape and Active Appearance Models.

Landmark files in, statistical models of shape and appearance, fitting by
analysis-by-synthesis, out come landmarks. Points are ``(N, 2)`` float64
``(x, y)`` arrays in 0-based pixel coordinates; images are numpy arrays as
OpenCV loads them.
"""

__version__ = "0.1.0"

from .errors import (AAMError, DatasetError, FitError, ImageError, LandmarkFileError, ModelFileError,
                     ParameterError, ParameterIndexError, ParameterTypeError, ShapeError, VideoError)
from .landmarks import (Dataset, load_dataset, read_asf, read_landmarks, read_ljson, read_pts,
                        write_asf, write_ljson, write_pts)
from . import geometry, procrustes
from .pca import PCA
from .shape_model import ShapeModel
from .warp import PiecewiseAffineWarp
from .texture_model import TextureModel
from .appearance import AppearanceModel
from .model import AAM
from .asm import ASM
from .loading import bundled_models, load_model
from .fitting import FitResult, Fitter
from .validation import read_image
from .detection import detect_faces
from .facemark import createFacemarkAAM
from . import synthetic
from .tracking import Tracker, TrackResult, calibrate_tracking, open_video, track_video

__all__ = [
    "AAMError", "DatasetError", "FitError", "ImageError", "LandmarkFileError", "ModelFileError",
    "ParameterError", "ParameterIndexError", "ParameterTypeError", "ShapeError", "Dataset", "load_dataset", "read_asf", "read_landmarks", "read_ljson", "read_pts",
    "write_asf", "write_ljson", "write_pts", "geometry", "procrustes", "PCA", "ShapeModel",
    "PiecewiseAffineWarp", "TextureModel", "AppearanceModel", "AAM", "ASM", "load_model", "bundled_models", "Fitter", "FitResult",
    "read_image",
    "synthetic", "detect_faces", "createFacemarkAAM", "Tracker", "TrackResult", "VideoError",
    "calibrate_tracking", "open_video", "track_video",
]
