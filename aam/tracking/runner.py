"""Running a tracker over a whole video: the loop, the CSV, the ``.pts`` files and the overlay video.

Examples
--------
>>> import tempfile, os
>>> video = aam.synthetic.make_video(5, seed=0)
>>> images, shapes = aam.synthetic.make_dataset(20, seed=1, image_size=video.image_size)
>>> model = aam.AAM.train(images, shapes, detector=False, start_regression={"n_samples": 2})
>>> with tempfile.TemporaryDirectory() as folder:
...     path, _ = aam.synthetic.write_video(os.path.join(folder, "talk.avi"), video)
...     summary = track_video(model, path, out_csv=os.path.join(folder, "track.csv"),
...                           box=aam.evaluation.bounding_box(video.points[0]), progress=False)
...     header = open(os.path.join(folder, "track.csv")).readline().strip().split(",")
>>> summary["frames"], header[:5]
(5, ['frame', 'state', 'quality', 'x0', 'y0'])
"""

from __future__ import annotations

import csv
import os
import time

import cv2
import numpy as np

from ..drawing import draw_label, draw_landmarks, to_bgr8
from ..errors import ParameterError, ParameterTypeError
from ..landmarks import write_pts
from ..outputs import output_file, output_folder
from ..progress import progress as progress_bar
from ..validation import as_bool, as_count
from ..video import VideoReader, VideoWriter, open_video
from .tracker import STATES, Tracker

__all__ = ["track_video", "draw_track", "csv_header"]


_STATE_COLOURS = {"tracking": (60, 220, 60), "uncertain": (0, 140, 255), "reacquired": (0, 220, 255),
                  "lost": (60, 60, 235), "missing": (160, 160, 160)}


def draw_track(frame: np.ndarray | None, result, contours=None) -> np.ndarray | None:
    """A BGR copy of `frame` with the tracked landmarks and the state written on it.

    Green: tracking, orange: uncertain, yellow: re-acquired, red text: lost.
    A missing frame (None) gives None.
    """
    if frame is None:
        return None
    out = to_bgr8(frame)
    colour = _STATE_COLOURS.get(result.state, (255, 255, 255))
    if result.points is not None:
        draw_landmarks(out, result.points, contours, colour)
    q = "" if not np.isfinite(result.quality) else f" q={result.quality:.2f}"
    return draw_label(out, f"{result.frame_index} {result.state}{q}", colour)


class _Overlay(VideoWriter):
    """The overlay video of :func:`track_video`: opened at the first frame, and a blank for a missing one."""

    def __init__(self, path, fps):
        super().__init__(path, fps, kind="overlay")

    def blank(self):
        if self.size is not None:
            w, h = self.size
            img = np.zeros((h, w, 3), np.uint8)
            cv2.putText(img, "missing", (5, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (160, 160, 160), 1, cv2.LINE_AA)
            self.write(img)


def csv_header(n_points: int, confidence: bool = False) -> list[str]:
    """The CSV header of :func:`track_video`: ``frame,state,quality,x0,y0,...`` (then ``c0,...`` with `confidence`)."""
    head = ["frame", "state", "quality"] + [f"{a}{i}" for i in range(n_points) for a in ("x", "y")]
    return head + ([f"c{i}" for i in range(n_points)] if confidence else [])


def _csv_row(result, n_points: int, confidence: bool = False) -> list:
    """One CSV row of :func:`track_video` (see :func:`csv_header`)."""
    if result.points is not None:
        coords = [f"{v:.3f}" for v in np.asarray(result.points).ravel().tolist()]
    else:
        coords = [""] * (2 * n_points)
    q = f"{result.quality:.4f}" if np.isfinite(result.quality) and result.state != "missing" else ""
    row = [result.frame_index, result.state, q] + coords
    if confidence:
        conf = getattr(result, "confidence", None) if result.points is not None else None
        row += [f"{v:.3f}" for v in conf.tolist()] if conf is not None else [""] * n_points
    return row


def track_video(model, source, *, out_csv: str | os.PathLike | None = None, pts_dir: str | os.PathLike | None = None,
                overlay: str | os.PathLike | None = None, box=None, progress: bool = True,
                tracker: Tracker | None = None, max_frames: int | None = None, on_frame=None,
                confidence: bool = False, **tracker_options) -> dict:
    """Track a face through a video file, camera or image folder.

    Parameters
    ----------
    model : aam.AAM or aam.ASM
    source : str, path-like, int or VideoReader
        As for :func:`open_video`.
    out_csv : path, optional
        One row per frame: ``frame,state,quality,x0,y0,...,x{N-1},y{N-1}``
        (0-based pixels; coordinates and quality empty where the frame is
        lost, state ``missing`` and all empty where it could not be decoded);
        with `confidence`, then ``c0,...,c{N-1}``, each point's confidence
        (:attr:`TrackResult.confidence`, empty without points).
        :func:`~aam.tracking.read_track_csv` reads it back.
    pts_dir : path, optional
        Write ``<frame:06d>.pts`` (1-based, as :func:`aam.write_pts`) for
        each frame with landmarks.
    overlay : path, optional
        Write a video (``.mp4``, ``.avi``, ...) of the frames with the
        landmarks drawn (:func:`draw_track`).
    box : (x, y, w, h), optional
        Landmark box of the face in the first frame (default: the detector).
    progress : bool
        Show a tqdm bar (frames per second).
    tracker : Tracker, optional
        Default ``Tracker(model, **tracker_options)``.
    max_frames : int, optional
        Stop after this many frames.
    on_frame : callable, optional
        Called as ``on_frame(frame, result)`` after each frame.
    confidence : bool
        Add the per-point confidence column group to the CSV (it costs a
        texture sample per frame, about as much as a frame-to-frame fit).

    Returns
    -------
    dict
        ``frames`` (rows: one per frame position, decoded or missing),
        ``tracking``, ``uncertain``, ``reacquired``, ``lost``, ``missing`` (counts),
        ``lost_fraction`` (of decoded frames), ``expected_frames`` (the
        count a file's header declares, else None), ``ended_early`` (the
        file ended before it: truncated or damaged, see
        :class:`aam.video.VideoReader`), ``seconds``, ``fps`` (end to end:
        decoding, tracking and writing), ``fps_tracking`` (time in
        :meth:`Tracker.update` only), ``median_update_ms``, ``thresholds``
        and the output paths.

    Raises
    ------
    VideoError
        The source cannot be opened (:func:`open_video`).
    ParameterTypeError
        `model` is not a model.
    ParameterError
        A bad `max_frames`, or an output that cannot be written (a folder
        where a file is expected or the reverse, a read-only folder, an
        unknown overlay extension): checked before the first frame.
    """
    if not (hasattr(model, "fit") and hasattr(model, "n_points")):
        raise ParameterTypeError(f"model: expected an aam.AAM or aam.ASM, got {type(model).__name__}")
    if max_frames is not None:
        max_frames = as_count(max_frames, "max_frames")
    confidence = as_bool(confidence, "confidence")
    if out_csv is not None:
        output_file(out_csv, name="out_csv")
    if pts_dir is not None:
        output_folder(pts_dir, name="pts_dir")
    reader = source if isinstance(source, VideoReader) else open_video(source)
    n_points = model.n_points
    contours = getattr(model, "contours", None)
    counts = {s: 0 for s in STATES}
    update_ms = []
    csv_file = writer = ov = bar = None
    n, t_start = 0, time.perf_counter()
    try:
        ov = _Overlay(overlay, reader.fps or 25.0) if overlay is not None else None
        if tracker is None:
            if reader.fps and "fps" not in tracker_options:
                tracker_options["fps"] = reader.fps
            tracker = Tracker(model, **tracker_options)
        elif tracker_options:
            raise ParameterError("track_video: give a tracker or tracker options, not both")
        if box is not None:
            tracker.start(box=box)
        else:
            tracker.reset()
        if out_csv is not None:
            csv_file = open(out_csv, "w", newline="", encoding="utf-8")
            writer = csv.writer(csv_file)
            writer.writerow(csv_header(n_points, confidence))
        total = reader.frame_count if max_frames is None else min(max_frames, reader.frame_count or max_frames)
        bar = progress_bar(total=total, desc="tracking", enabled=progress, unit="frame")
        t_start = time.perf_counter()
        for frame in reader:
            if max_frames is not None and n >= max_frames:
                break
            result = tracker.update(frame)
            n += 1
            counts[result.state] += 1
            update_ms.append(result.time_ms)
            if writer is not None:
                writer.writerow(_csv_row(result, n_points, confidence))
            if pts_dir is not None and result.points is not None:
                write_pts(os.path.join(pts_dir, f"{result.frame_index:06d}.pts"), result.points)
            if ov is not None:
                if frame is None:
                    ov.blank()
                else:
                    ov.write(draw_track(frame, result, contours))
            if on_frame is not None:
                on_frame(frame, result)
            bar.update(1)
            if n % 25 == 0:
                bar.set_postfix(lost=counts["lost"], missing=counts["missing"], refresh=False)
    finally:
        seconds = time.perf_counter() - t_start
        if bar is not None:
            bar.close()
        if csv_file is not None:
            csv_file.close()
        if ov is not None:
            ov.close()
        reader.close()
    outputs = {"csv": out_csv, "pts_dir": pts_dir, "overlay": overlay}
    return _summary(reader, counts, n, seconds, update_ms, tracker, outputs)


def _summary(reader: VideoReader, counts: dict, n: int, seconds: float, update_ms: list, tracker: Tracker,
             outputs: dict) -> dict:
    """The dict :func:`track_video` returns."""
    decoded = n - counts["missing"]
    busy = sum(update_ms) / 1e3
    return {
        "source": reader.source,
        "frames": n,
        "tracking": counts["tracking"],
        "uncertain": counts["uncertain"],
        "reacquired": counts["reacquired"],
        "lost": counts["lost"],
        "missing": counts["missing"],
        "lost_fraction": counts["lost"] / decoded if decoded else float("nan"),
        "expected_frames": reader.frame_count if reader.kind == "file" else None,
        "ended_early": reader.ended_early,
        "seconds": seconds,
        "fps": n / seconds if seconds > 0 else float("nan"),
        "fps_tracking": n / busy if busy > 0 else float("nan"),
        "median_update_ms": float(np.median(update_ms)) if update_ms else float("nan"),
        "thresholds": dict(tracker.thresholds),
        **{key: None if path is None else os.fspath(path) for key, path in outputs.items()},
    }
