"""aam: classical 2-D Active Shape and Active Appearance Models.

Landmark files in, statistical models of shape and appearance, fitting by
analysis-by-synthesis, out come landmarks. Points are ``(N, 2)`` float64
``(x, y)`` arrays in 0-based pixel coordinates; images are numpy arrays as
OpenCV loads them.
"""

__version__ = "0.1.0"

import importlib

from .errors import (AAMError, DatasetError, FitError, ImageError, LandmarkFileError, ModelFileError,
                     ParameterError, ParameterIndexError, ParameterTypeError, ShapeError, VideoError)

# Everything else is imported on first use (PEP 562), so that a script which only loads a model and
# fits it imports only what fitting needs: ``import aam`` costs the exceptions above, nothing more.
_LAZY = {
    "landmarks": ("Dataset", "load_dataset", "read_asf", "read_landmarks", "read_ljson", "read_pts",
                  "write_asf", "write_ljson", "write_pts"),
    "pca": ("PCA",),
    "shape_model": ("ShapeModel",),
    "warp": ("PiecewiseAffineWarp",),
    "texture_model": ("TextureModel",),
    "appearance": ("AppearanceModel",),
    "model": ("AAM",),
    "asm": ("ASM",),
    "loading": ("bundled_models", "load_model"),
    "fitting": ("FitResult", "Fitter"),
    "validation": ("read_image",),
    "detection": ("detect_faces",),
    "facemark": ("createFacemarkAAM",),
    "tracking": ("Tracker", "TrackResult", "calibrate_tracking", "open_video", "track_video"),
}
_HOME = {name: module for module, names in _LAZY.items() for name in names}
_SUBMODULES = ("geometry", "procrustes", "synthetic", "space", "batch", "tracking", "evaluation")

__all__ = [
    "AAMError", "DatasetError", "FitError", "ImageError", "LandmarkFileError", "ModelFileError",
    "ParameterError", "ParameterIndexError", "ParameterTypeError", "ShapeError", "VideoError",
    *_HOME, *_SUBMODULES,
]


def __getattr__(name: str):
    if name in _HOME:
        value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module 'aam' has no attribute {name!r}")
    globals()[name] = value          # the next access is a plain attribute
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
