"""Tracking landmarks through a video: fit each frame from the last one.

- :mod:`.tracker`: :class:`Tracker` (frame to frame, loss and re-acquisition)
  and :class:`TrackResult`;
- :mod:`.motion`: the constant-velocity prediction of the next shape;
- :mod:`.smoothing`: One-Euro smoothing of the reported landmarks;
- :mod:`.calibration`: the loss and doubt thresholds, measured on landmarked images;
- :mod:`.confidence`: per-point confidence of a fit (local appearance residual);
- :mod:`.runner`: :func:`track_video`, a tracker over a whole video with its
  CSV, ``.pts`` files and overlay video; :mod:`.csv_file` reads the CSV back.

Video files, cameras and folders of frames are read by :mod:`aam.video`
(:func:`open_video`, re-exported here).
"""

from ..errors import VideoError
from ..video import VideoReader, open_video
from .calibration import calibrate_tracking
from .confidence import PointConfidence
from .csv_file import read_track_csv
from .motion import predict_shape, residual_motion
from .runner import csv_header, draw_track, track_video
from .smoothing import LandmarkSmoother, OneEuroFilter, make_smoother
from .tracker import DEFAULT_TRACK_CRITERIA, STATES, TRACKING_FRAME_PIXELS, Tracker, TrackResult, quality_score

__all__ = ["TrackResult", "Tracker", "OneEuroFilter", "LandmarkSmoother", "make_smoother", "VideoError",
           "VideoReader", "open_video", "track_video", "calibrate_tracking", "draw_track", "csv_header",
           "predict_shape", "residual_motion", "STATES", "DEFAULT_TRACK_CRITERIA", "TRACKING_FRAME_PIXELS",
           "PointConfidence", "read_track_csv", "quality_score"]
