"""Reading and writing video: files, cameras and folders of frame images.

:func:`open_video` opens a video file, a camera or a folder of images as a
:class:`VideoReader`, which yields BGR ``uint8`` frames in order and None
for a frame that cannot be decoded.  :class:`VideoWriter` writes frames to
a video file whose codec follows its extension (:data:`CODECS`, the one
table for the whole library).

Examples
--------
>>> import tempfile
>>> frames = [np.full((48, 64, 3), 40 * i, np.uint8) for i in range(3)]
>>> with tempfile.TemporaryDirectory() as folder:
...     with VideoWriter(f"{folder}/clip.avi", fps=25.0) as writer:
...         for frame in frames:
...             writer.write(frame)
...     with open_video(f"{folder}/clip.avi") as reader:
...         [frame.shape for frame in reader]
[(48, 64, 3), (48, 64, 3), (48, 64, 3)]
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator, Sequence

import cv2
import numpy as np

from .drawing import to_bgr8
from .errors import ParameterError, ParameterTypeError, VideoError
from .limits import MAX_IMAGE_PIXELS
from .outputs import output_file
from .validation import as_count, check_image

__all__ = [
    "CODECS",
    "FRAME_EXTENSIONS",
    "VideoReader",
    "VideoWriter",
    "codecs_for",
    "natural_key",
    "open_video",
]

#: Image file extensions :func:`open_video` reads from a folder (compared lower-case).
FRAME_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm", ".pbm", ".jp2")

#: FourCC codes :class:`VideoWriter` tries for each file extension, in order
#: (``mp4v`` and ``MJPG`` are in the OpenCV wheels).
CODECS = {".mp4": ("mp4v", "avc1"), ".m4v": ("mp4v",), ".mov": ("mp4v",),
          ".avi": ("MJPG", "XVID", "mp4v"), ".mkv": ("MJPG", "mp4v")}


# ---------------------------------------------------------------------------
# reading

def natural_key(name: str) -> list:
    """Sort key putting ``frame2`` before ``frame10`` (digit runs compare as numbers, case ignored).

    Examples
    --------
    >>> sorted(["f10.png", "F2.png", "f1.png"], key=natural_key)
    ['f1.png', 'F2.png', 'f10.png']
    """
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", name)]


class VideoReader:
    """Frames of a video file, a camera or a folder of images, in order, one per frame position.

    Iterating gives BGR ``uint8`` frames, or None for a frame that cannot be
    decoded: a corrupt image in a folder, or a frame of a file that fails to
    decode or that the container skips. Frames of a file are placed by their
    timestamps (``CAP_PROP_POS_MSEC`` times the frame rate) where the
    container has them (MKV, MP4, ...), else by counting reads, so a frame
    lost in the middle is a None at its position and the frames after it
    keep their numbers. When the file ends before the frame count its header
    declares, :attr:`ended_early` says so (a truncated file, or frames lost
    without a trace: an AVI has no timestamps, so frames cut out of one
    shift the later ones and only the short count shows it). Use
    :func:`open_video` to make one.

    Attributes
    ----------
    source : str
    kind : {"file", "camera", "folder"}
    fps : float or None
    frame_count : int or None
        Exact for a folder, what the header declares for a file, None for a camera.
    position : int
        Frames given so far (decoded or None).
    ended_early : bool
        True once a file has ended before `frame_count` frames.
    """

    #: Failed reads in a row after which a file or camera is taken to have ended.
    MAX_FAILED_READS = 25
    #: Largest jump of a timestamp, in frames, taken as frames lost (a larger one is not believed).
    MAX_TIMESTAMP_GAP = 10_000

    def __init__(self, source: str, kind: str, fps: float | None, frame_count: int | None,
                 capture: cv2.VideoCapture | None = None, files: Sequence[str] | None = None):
        self.source, self.kind = source, kind
        self.fps, self.frame_count = fps, frame_count
        self.position, self.ended_early = 0, False
        self._capture, self._files = capture, files
        self._pending = None                     # (position, frame) read ahead by open_video
        # timestamps place frames once two clean reads in a row are one frame apart ("unknown" until then)
        self._timestamps = "unknown" if kind == "file" and fps else "off"
        self._first_stamp = None

    def __len__(self) -> int:
        if self.frame_count is None:
            raise ParameterTypeError(f"{self.source}: a camera has no length")
        return self.frame_count

    def __iter__(self) -> Iterator[np.ndarray | None]:
        if self.kind == "folder":
            for path in self._files[self.position:]:
                self.position += 1
                yield _read_frame_file(path)
            return
        while True:
            if self._pending is None:
                self._pending = self._read()
            if self._pending is None:
                break
            (where, frame), self._pending = self._pending, None
            while self.position < where:
                self.position += 1
                yield None
            self.position += 1
            yield frame
        if self.kind == "file" and self.frame_count is not None and self.position < self.frame_count:
            self.ended_early = True
        self.close()

    def _read(self) -> tuple[int, np.ndarray] | None:
        """The next decoded frame and its position, or None when the source has ended."""
        cap, failed = self._capture, 0
        while cap.isOpened():
            ok, frame = cap.read()
            if ok and frame is not None:
                return self._place(cap, failed), frame
            failed += 1
            if failed >= self.MAX_FAILED_READS:
                break
            count = self.frame_count if self.kind == "file" else None
            if count is not None and self.position <= count < self.position + failed:
                break                            # past the declared end (unless the header is known to lie)
        return None

    def _place(self, cap: cv2.VideoCapture, failed: int) -> int:
        """The position of the frame just decoded after `failed` failed reads."""
        counted = self.position + failed
        if self._timestamps == "off":
            return counted
        ms = cap.get(cv2.CAP_PROP_POS_MSEC)
        stamp = round(ms * self.fps / 1000.0) if math.isfinite(ms) and ms >= 0 else -1
        if self._timestamps == "unknown":
            previous, self._first_stamp = self._first_stamp, stamp
            if previous is not None and failed == 0:
                self._timestamps = "on" if stamp == previous + 1 and stamp > 0 else "off"
            return counted
        if stamp < self.position or stamp - self.position > self.MAX_TIMESTAMP_GAP:
            self._timestamps = "off"             # no timestamps after all, or ones that cannot be true
            return counted
        return stamp

    def close(self) -> None:
        """Release the file or camera (a folder holds nothing open)."""
        if self._capture is not None:
            self._capture.release()

    def __enter__(self) -> VideoReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"VideoReader({self.source!r}, kind={self.kind!r}, frames={self.frame_count}, fps={self.fps})"


def _read_frame_file(path: str) -> np.ndarray | None:
    """A frame image of a folder as BGR ``uint8``, or None when it cannot be decoded (or is past the limits)."""
    try:
        if not os.path.isfile(path) or not 0 < os.path.getsize(path) <= 4 * MAX_IMAGE_PIXELS:
            return None
        return cv2.imdecode(np.fromfile(path, dtype=np.uint8), cv2.IMREAD_COLOR)
    except (OSError, cv2.error):     # unreadable, or a header declaring more pixels than OpenCV decodes
        return None


def _check_frame_size(width: float, height: float, path: str) -> None:
    """Refuse frames past :data:`aam.limits.MAX_IMAGE_PIXELS` (as the header declares them, then as decoded)."""
    if width * height > MAX_IMAGE_PIXELS:
        raise VideoError(f"{path}: frames of {int(width)}x{int(height)} pixels are too large "
                         f"(at most {MAX_IMAGE_PIXELS} pixels)")


def open_video(source: str | os.PathLike | int) -> VideoReader:
    """Open a video file, a camera (an int or a digit string) or a folder of images.

    A folder's images (:data:`FRAME_EXTENSIONS`) are read in natural name
    order (``frame2`` before ``frame10``). A file is opened when one of its
    first :attr:`VideoReader.MAX_FAILED_READS` frames decodes; those before
    it are given as None.

    Parameters
    ----------
    source : str, path-like or int

    Returns
    -------
    VideoReader

    Raises
    ------
    VideoError
        The source does not exist, cannot be opened, holds no frame (an
        empty video or a folder without images), or frames larger than
        :data:`aam.limits.MAX_IMAGE_PIXELS`.

    Examples
    --------
    >>> import cv2, tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     for i in (10, 2, 1):
    ...         _ = cv2.imwrite(f"{folder}/frame{i}.png", np.full((8, 8, 3), i, np.uint8))
    ...     reader = open_video(folder)
    ...     len(reader), [int(frame[0, 0, 0]) for frame in reader]
    (3, [1, 2, 10])
    """
    if isinstance(source, (bool, np.bool_)):
        raise VideoError(f"source: expected a path or a camera index, got {source!r}")
    if isinstance(source, (int, np.integer)) or (isinstance(source, str) and source.strip().isdigit()):
        index = int(source)
        if index < 0:
            raise VideoError(f"source: a camera index is >= 0, got {index}")
        cap = cv2.VideoCapture(index)
        if not cap.isOpened():
            cap.release()
            raise VideoError(f"camera {index}: cannot be opened")
        fps = cap.get(cv2.CAP_PROP_FPS)
        return VideoReader(f"camera {index}", "camera", fps if fps and fps > 0 else None, None, capture=cap)
    try:
        path = os.fspath(source)
    except TypeError:
        raise VideoError(f"source: expected a path or a camera index, got {type(source).__name__}") from None
    if not path:
        raise VideoError("source: an empty path")
    if os.path.isdir(path):
        files = sorted((f for f in os.listdir(path) if os.path.splitext(f)[1].lower() in FRAME_EXTENSIONS),
                       key=natural_key)
        if not files:
            raise VideoError(f"{path}: the folder holds no image files "
                             f"(looked for {', '.join(FRAME_EXTENSIONS)})")
        return VideoReader(path, "folder", None, len(files), files=[os.path.join(path, f) for f in files])
    if not os.path.exists(path):
        raise VideoError(f"{path}: no such video file or folder")
    if os.path.getsize(path) == 0:
        raise VideoError(f"{path}: an empty file, not a video")
    cap = cv2.VideoCapture(path)
    if not cap.isOpened():
        cap.release()
        raise VideoError(f"{path}: OpenCV cannot open it as a video")
    try:
        _check_frame_size(cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT), path)
        fps = cap.get(cv2.CAP_PROP_FPS)
        fps = fps if math.isfinite(fps) and fps > 0 else None
        count = cap.get(cv2.CAP_PROP_FRAME_COUNT)
        count = int(count) if math.isfinite(count) and 0 < count < 2 ** 62 else None
        reader = VideoReader(path, "file", fps, count, capture=cap)
        reader._pending = reader._read()
        if reader._pending is None:
            raise VideoError(f"{path}: the video holds no readable frame (empty, damaged or unsupported)")
        frame = reader._pending[1]
        _check_frame_size(frame.shape[1], frame.shape[0], path)
    except BaseException:
        cap.release()
        raise
    return reader


# ---------------------------------------------------------------------------
# writing

def codecs_for(path: str | os.PathLike, *, kind: str = "video") -> tuple[str, ...]:
    """The FourCC codes :class:`VideoWriter` tries for `path`, from its extension.

    Parameters
    ----------
    path : str or path-like
    kind : str
        What the file is (``"video"``, ``"overlay"``), for the error message.

    Raises
    ------
    VideoError
        The extension is not one of :data:`CODECS`.

    Examples
    --------
    >>> codecs_for("talk.AVI")
    ('MJPG', 'XVID', 'mp4v')
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in CODECS:
        raise VideoError(f"{path}: unsupported {kind} extension {ext or '(none)'!r} "
                         f"(expected one of {', '.join(sorted(CODECS))})")
    return CODECS[ext]


def _frame_size(size) -> tuple[int, int]:
    """`size` as ``(width, height)``, two positive ints of at most :data:`MAX_IMAGE_PIXELS` pixels."""
    try:
        width, height = size
    except (TypeError, ValueError):
        raise ParameterError(f"size: expected (width, height), two positive integers, got {size!r}") from None
    width, height = as_count(width, "size", minimum=1), as_count(height, "size", minimum=1)
    if width * height > MAX_IMAGE_PIXELS:
        raise ParameterError(f"size: {width}x{height} is too large (at most {MAX_IMAGE_PIXELS} pixels)")
    return width, height


class VideoWriter:
    """Write BGR frames to a video file, the codec chosen by the file's extension.

    The codecs of :data:`CODECS` for the extension are tried in order until
    one opens. The file is opened when its frame size is known: now if
    `size` is given, else at the first frame. Later frames of another size
    are resized to it; gray and float frames are converted to BGR ``uint8``.

    Parameters
    ----------
    path : str or path-like
        ``.mp4``, ``.m4v``, ``.mov``, ``.avi`` or ``.mkv``; missing folders are created.
    fps : float
        Frame rate written into the file.
    size : (width, height), optional
        Frame size (default: that of the first frame).
    kind : str
        What the file is (``"video"``, ``"overlay"``), for the error messages.

    Attributes
    ----------
    path : str
    fps : float
    codecs : tuple of str
        The FourCC codes to try, in order.
    size : (width, height) or None
        None until the file is opened.

    Raises
    ------
    VideoError
        Unsupported extension, or no codec of its list opens (on opening).
    ParameterError
        `fps` is not a positive number, `size` not two positive integers
        (at most :data:`aam.limits.MAX_IMAGE_PIXELS` pixels), or `path` cannot
        be written (a folder, under a file, in a read-only folder), checked
        before any frame.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     with VideoWriter(f"{folder}/grey.mkv", fps=10.0, size=(64, 48)) as writer:
    ...         writer.write(np.full((48, 64), 128, np.uint8))
    ...     writer.size
    (64, 48)
    """

    def __init__(self, path: str | os.PathLike, fps: float = 25.0, size: Sequence[int] | None = None, *,
                 kind: str = "video"):
        self.path = os.fspath(path)
        self.codecs = codecs_for(self.path, kind=kind)
        try:
            self.fps = float(fps)
        except (TypeError, ValueError):
            raise ParameterError(f"fps: expected a positive number, got {fps!r}") from None
        if not (self.fps > 0 and math.isfinite(self.fps)):
            raise ParameterError(f"fps: expected a positive number, got {fps!r}")
        if size is not None:
            size = _frame_size(size)
        output_file(self.path, name=kind)
        self.size = None
        self._writer = None
        if size is not None:
            self._open(*size)

    def _open(self, width, height):
        for code in self.codecs:
            writer = cv2.VideoWriter(self.path, cv2.VideoWriter_fourcc(*code), self.fps, (width, height), True)
            if writer.isOpened():
                self._writer, self.size = writer, (width, height)
                return
            writer.release()
        ext = os.path.splitext(self.path)[1]
        raise VideoError(f"{self.path}: OpenCV has no working codec for {ext} "
                         f"(tried {', '.join(self.codecs)}); try .avi (MJPG)")

    def write(self, frame: np.ndarray) -> None:
        """Append one frame: an ``(H, W)`` gray or ``(H, W, 3)`` BGR image."""
        check_image(frame, name="frame")
        if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != 3:
            frame = to_bgr8(frame)
        if self._writer is None:
            self._open(frame.shape[1], frame.shape[0])
        if (frame.shape[1], frame.shape[0]) != self.size:
            frame = cv2.resize(frame, self.size)
        self._writer.write(np.ascontiguousarray(frame))

    def close(self) -> None:
        """Finish the file (nothing to do when no frame opened it)."""
        if self._writer is not None:
            self._writer.release()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"VideoWriter({self.path!r}, fps={self.fps}, size={self.size})"
