"""Synthetic video: a talking, moving, blinking face with exact landmarks on every frame.

:func:`make_video` gives a :class:`SyntheticVideo` -- frames, per-frame
landmarks, the trajectory -- with a sudden jump and a run of frames without
a face, for testing tracking; :func:`write_video` writes it to a video file
with its ground truth beside it, and :func:`damage_video` writes a damaged
copy of an AVI file (corrupt frames, frames cut out, a truncated file, a
frame count that lies), for testing how a reader copes.

Examples
--------
>>> from aam.synthetic import make_video
>>> video = make_video(6, seed=0, image_size=(96, 80), jump_at=3, no_face=(4, 5))
>>> video.face_present.tolist()
[True, True, True, True, False, True]
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence

import cv2
import numpy as np

from ..errors import SyntheticError, VideoError
from ..outputs import output_file
from ..video import VideoWriter, codecs_for
from .arguments import as_count, as_nonnegative, as_parameters, as_size, child_rngs
from .faces import Expression, Identity, Pose, face_half_extent, face_shape, sample_identity
from .render import make_background, make_lighting, muted_colour, render_scene

__all__ = ["SyntheticVideo", "make_video", "write_video", "damage_video"]


@dataclasses.dataclass(eq=False)
class SyntheticVideo:
    """A synthetic face video with exact ground truth (see :func:`make_video`).

    Attributes
    ----------
    frames : sequence of (H, W, 3) uint8 ndarray
        A list, or (``lazy=True``) a sequence rendering each frame on access.
    points : (T, 68, 2) float64 ndarray
        Ground-truth landmarks; NaN on frames without a face.
    face_present : (T,) bool ndarray
    identity : Identity
    poses, expressions : list of Pose, list of Expression
        The trajectory (also on frames where the face is hidden).
    jump_at : tuple of int
        Frames ``t`` where the face jumps between frames ``t - 1`` and ``t``.
    no_face : tuple of (start, stop)
        Half-open frame ranges without a face.
    fps : float
    image_size : (width, height)
    seed : int
    occluded : (T, 68) bool ndarray
        Landmarks hidden behind the occluding hand (all False without `occlusion`).
    occlusion, fast_motion : tuple of (start, stop)
        Ranges where a hand passes in front of the face, and where the face
        sweeps fast across the image and back.
    """

    frames: Sequence
    points: np.ndarray
    face_present: np.ndarray
    identity: Identity
    poses: list
    expressions: list
    jump_at: tuple
    no_face: tuple
    fps: float
    image_size: tuple
    seed: int
    occluded: np.ndarray = None
    occlusion: tuple = ()
    fast_motion: tuple = ()

    def __len__(self) -> int:
        return len(self.face_present)


class _VideoFrames(Sequence):
    """Frames rendered on demand, identical to the eager ones."""

    def __init__(self, canvas, offsets, points, present, ident, light, noise_sigma, noise_seed,
                 blur_sigma, size, clothes, occluders=None):
        self._occluders = occluders or {}
        self._canvas, self._offsets = canvas, offsets
        self._points, self._present = points, present
        self._ident, self._light = ident, light
        self._noise_sigma, self._noise_seed = noise_sigma, noise_seed
        self._blur, self._size, self._clothes = blur_sigma, size, clothes

    def __len__(self):
        return len(self._present)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self[i] for i in range(len(self))[index]]
        t = range(len(self))[index]
        w, h = self._size
        ox, oy = self._offsets[t]
        if ox == 0.0 and oy == 0.0 and self._canvas.shape[:2] == (h, w):
            bg = self._canvas
        else:
            m = np.float32([[1, 0, -ox], [0, 1, -oy]])
            bg = cv2.warpAffine(self._canvas, m, (w, h), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REFLECT)
        pts = self._points[t] if self._present[t] else None
        rng = np.random.default_rng([self._noise_seed, t])
        return render_scene(pts, self._ident, bg, self._light, self._noise_sigma, rng, self._blur, True,
                            self._clothes, self._occluders.get(t))


def _events(value, default, n_frames, name, pairs):
    if value is None:
        value = default
    if pairs:
        value = tuple(value)
        if len(value) == 2 and all(isinstance(v, (int, np.integer)) for v in value):
            value = (value,)
        out = []
        for item in value:
            try:
                a, b = (int(v) for v in item)
            except (TypeError, ValueError):
                raise SyntheticError(f"{name}: expected (start, stop) pairs, got {item!r}") from None
            if not 0 <= a < b <= n_frames:
                raise SyntheticError(f"{name}: range {(a, b)} is not inside [0, {n_frames}]")
            out.append((a, b))
        return tuple(out)
    if isinstance(value, (int, np.integer)):
        value = (value,)
    out = tuple(sorted(int(v) for v in value))
    for v in out:
        if not 0 < v < n_frames:
            raise SyntheticError(f"{name}: frame {v} is not inside (0, {n_frames})")
    return out


def _sinusoids(rng, t, periods, amplitudes):
    """Sum of sinusoids with seeded phases; periods in frames."""
    out = np.zeros_like(t)
    for p, a in zip(periods, amplitudes):
        out += a * np.sin(2.0 * np.pi * t / (p * rng.uniform(0.8, 1.25)) + rng.uniform(0, 2 * np.pi))
    return out


def make_video(n_frames: int = 300, *, seed: int = 0, image_size: Sequence[int] = (320, 240),
               jump_at: int | Sequence[int] | None = None, no_face: Sequence | None = None, fps: float = 25.0,
               face_size: float = 0.42, clutter: bool = True, lighting: bool = True, noise_sigma: float = 3.0,
               blur_sigma: float = 0.8, background_motion: float = 6.0, identity: Identity | dict | None = None,
               lazy: bool = False, head_turn: float = 0.0, occlusion: Sequence = (),
               fast_motion: Sequence = ()) -> SyntheticVideo:
    """A synthetic talking-face video with exact per-frame landmarks.

    One identity throughout.  Pose and expression follow smooth seeded
    trajectories (sums of low-frequency sinusoids): a few degrees of head
    rotation, drifting position and scale, a talking mouth, a slow smile and
    brow movement, and blinks every few seconds.  At each frame of
    `jump_at` the face jumps by a sizable fraction of the image (a step of
    the position between frame ``t - 1`` and frame ``t``); frames in
    `no_face` show only the background.  The clutter background pans slowly.

    Parameters
    ----------
    n_frames : int
    seed : int
    image_size : (width, height)
    jump_at : int or sequence of int, optional
        Default: one jump at ``n_frames // 2`` (frame 150 of 300).  ``()``: none.
    no_face : (start, stop) or sequence of them, optional
        Half-open ranges of frames without a face.  Default: 10 frames
        (``n_frames // 30``) from ``n_frames * 11 // 15`` (220 - 229 of 300).
        ``()``: none.
    fps : float
        Frame rate the trajectory's frequencies are meant for (and the one
        :func:`write_video` uses).
    face_size : float
        Mean face width as a fraction of ``min(width, height)``.
    clutter, lighting, noise_sigma, blur_sigma
        As in :func:`render_face`; the lighting is fixed, the noise new in
        every frame.
    background_motion : float
        Amplitude in pixels of the slow pan of the background (0: static).
    identity : Identity, optional
        Default: drawn from the seed.
    lazy : bool
        Render frames on access instead of now (same pixels).
    head_turn : float
        Amplitude in degrees of a head turn left and right (yaw, period 80
        frames; :func:`~aam.synthetic.faces.turn_points`); 0: none.
    occlusion : (start, stop) or sequence of them
        Ranges of frames in which a hand (a skin-coloured ellipse) sweeps
        across the lower face from left to right; the landmarks it covers
        are marked in ``occluded``.
    fast_motion : (start, stop) or sequence of them
        Ranges in which the face sweeps a quarter of the image width
        sideways and back (up to about ``0.8 * width / (stop - start)``
        pixels a frame).

    Returns
    -------
    SyntheticVideo

    Examples
    --------
    >>> video = make_video(40, seed=0, jump_at=20, no_face=(30, 33))
    >>> len(video.frames), video.points.shape, int(video.face_present.sum())
    (40, (40, 68, 2), 37)
    """
    n = as_count(n_frames, "n_frames")
    seed = as_count(seed, "seed")
    w, h = as_size(image_size)
    jumps = _events(jump_at, (n // 2,) if n > 1 else (), n, "jump_at", False)
    hidden = _events(no_face, ((n * 11 // 15, n * 11 // 15 + max(n // 30, 1)),) if n >= 4 else (),
                     n, "no_face", True)
    hands = _events(occlusion, (), n, "occlusion", True)
    sweeps = _events(fast_motion, (), n, "fast_motion", True)
    head_turn = as_nonnegative(head_turn, "head_turn")
    if head_turn > 60:
        raise SyntheticError(f"head_turn: at most 60 degrees, got {head_turn!r}")
    noise_sigma = as_nonnegative(noise_sigma, "noise_sigma")
    blur_sigma = as_nonnegative(blur_sigma, "blur_sigma")
    motion = as_nonnegative(background_motion, "background_motion")
    master = np.random.default_rng(seed)
    id_rng, traj_rng, jump_rng, bg_rng, light_rng, noise_rng, extra_rng = child_rngs(master, 7)
    ident = sample_identity(id_rng) if identity is None else as_parameters(identity, Identity, "identity")
    t = np.arange(n, dtype=np.float64)
    side = min(w, h)
    scale0 = face_size * side

    # pose trajectory
    angle = _sinusoids(traj_rng, t, (170.0, 63.0), (6.0, 2.5))
    scale = scale0 * (1.0 + _sinusoids(traj_rng, t, (210.0, 90.0), (0.05, 0.02)))
    drift_x = _sinusoids(traj_rng, t, (150.0, 70.0), (0.025 * w, 0.01 * w))
    drift_y = _sinusoids(traj_rng, t, (130.0, 80.0), (0.02 * h, 0.01 * h))
    # expression trajectory: talking (with pauses), slow smile / brows, blinks
    talk = 0.5 + 0.5 * np.sin(2 * np.pi * t / 9.0 + traj_rng.uniform(0, 2 * np.pi)) \
        * np.sin(2 * np.pi * t / 23.0 + traj_rng.uniform(0, 2 * np.pi))
    envelope = np.clip(0.6 + _sinusoids(traj_rng, t, (120.0,), (0.8,)), 0.0, 1.0)
    mouth = np.clip(talk * envelope * 0.8, 0.0, 1.0)
    smile = 0.3 + _sinusoids(traj_rng, t, (160.0, 75.0), (0.3, 0.12))
    brows = 0.1 + _sinusoids(traj_rng, t, (110.0, 47.0), (0.35, 0.15))
    eyes = np.full(n, 1.0)
    nxt = traj_rng.uniform(20.0, 80.0)
    while nxt < n:
        k = np.abs(t - nxt)
        eyes = np.minimum(eyes, np.clip(k / 3.0, 0.0, 1.0) ** 1.5 * 0.95 + 0.05)
        nxt += traj_rng.uniform(60.0, 130.0)

    # face position: piecewise constant between jumps, jumps of at least a quarter image
    max_angle = float(np.max(np.abs(angle))) if n else 0.0
    hx, hy = face_half_extent(max_angle)
    smax = float(np.max(scale)) if n else scale0
    mx = hx * smax + 0.025 * w + 0.015 * w + 0.03 * side
    my = hy * smax + 0.02 * h + 0.01 * h + 0.03 * side
    lo = np.array([mx, my])
    hi = np.array([w - 1 - mx, h - 1 - my])
    hi = np.maximum(hi, lo)
    mid = 0.5 * (lo + hi)
    centres = [lo + jump_rng.uniform(0.25, 0.75, 2) * (hi - lo)]
    min_jump = 0.25 * min(w, h)
    for _ in jumps:
        prev = centres[-1]
        for _attempt in range(50):
            cand = lo + jump_rng.uniform(0.0, 1.0, 2) * (hi - lo)
            if np.hypot(*(cand - prev)) >= min_jump:
                break
        else:       # not enough room: go to the far side of the allowed box
            cand = np.where(prev < mid, hi, lo)
        centres.append(cand)
    segment = np.searchsorted(np.array(jumps, dtype=np.int64), np.arange(n), side="right")
    cx = np.array([centres[s][0] for s in segment]) + drift_x
    cy = np.array([centres[s][1] for s in segment]) + drift_y
    _sweep(cx, sweeps, w, mx)
    yaw = head_turn * np.sin(2.0 * np.pi * t / 80.0) if head_turn > 0 else np.zeros(n)

    poses = [Pose(float(angle[i]), float(scale[i]), float(cx[i]), float(cy[i]), float(yaw[i])) for i in range(n)]
    exprs = [Expression(float(mouth[i]), float(smile[i]), float(brows[i]), float(eyes[i])) for i in range(n)]
    present = np.ones(n, dtype=bool)
    for a, b in hidden:
        present[a:b] = False
    points = np.stack([face_shape(ident, e, p) for e, p in zip(exprs, poses)]) if n else np.zeros((0, 68, 2))
    points[~present] = np.nan
    occluded, occluders = _hand(hands, poses, points, present, ident, n)

    # background: a larger clutter canvas panning slowly
    pad = int(math.ceil(motion)) + 1 if motion > 0 else 0
    canvas = make_background(bg_rng, w + 2 * pad, h + 2 * pad, clutter=clutter)
    offsets = np.zeros((n, 2))
    if motion > 0:
        offsets[:, 0] = pad + _sinusoids(bg_rng, t, (400.0,), (motion,))
        offsets[:, 1] = pad + _sinusoids(bg_rng, t, (330.0,), (motion,))
    light = make_lighting(light_rng, w, h, enabled=lighting)
    noise_seed = int(noise_rng.integers(0, 2 ** 63))
    frames = _VideoFrames(canvas, offsets, points, present, ident, light, noise_sigma, noise_seed,
                          blur_sigma, (w, h), muted_colour(extra_rng, lo=30.0, hi=200.0, chroma=60.0), occluders)
    if not lazy:
        frames = [frames[i] for i in range(n)]
    return SyntheticVideo(frames=frames, points=points, face_present=present, identity=ident,
                          poses=poses, expressions=exprs, jump_at=jumps, no_face=hidden, fps=float(fps),
                          image_size=(w, h), seed=seed, occluded=occluded, occlusion=hands, fast_motion=sweeps)


def _sweep(cx, ranges, w, margin):
    """Move the face centres `cx` (in place) a quarter of the width `w` out and back in each range,
    towards the side with more room, keeping `margin` from the borders."""
    for a, b in ranges:
        u = np.arange(b - a) / max(b - a - 1, 1)
        towards = 1.0 if cx[a] < 0.5 * (w - 1) else -1.0
        cx[a:b] = np.clip(cx[a:b] + towards * 0.25 * w * np.sin(np.pi * u), margin, max(w - 1 - margin, margin))


def _hand(ranges, poses, points, present, ident, n):
    """The occluding hand of each frame in `ranges`: ``occluded`` (n, 68) and ``{frame: [(polygon, colour)]}``.

    An ellipse 0.56 x 0.84 face widths, skin-coloured but clearly lighter
    (on a dark face) or darker than the face, sweeping from one face width left of the face centre to one right
    at the height of the mouth.
    """
    occluded = np.zeros((n, 68), dtype=bool)
    occluders = {}
    skin = np.asarray(ident.skin, dtype=np.float64)
    colour = np.clip(skin * 1.4 + 50.0 if skin.mean() < 120 else skin * 0.55, 0.0, 255.0)
    for a, b in ranges:
        for t in range(a, b):
            pose = poses[t]
            u = (t - a) / max(b - a - 1, 1)
            th = math.radians(pose.angle)
            right, down = np.array([math.cos(th), -math.sin(th)]), np.array([math.sin(th), math.cos(th)])
            centre = np.array([pose.tx, pose.ty]) + pose.scale * ((-1.0 + 2.0 * u) * right + 0.3 * down)
            ax, ay = 0.28 * pose.scale, 0.42 * pose.scale
            k = 2.0 * np.pi * np.arange(48) / 48
            polygon = centre + np.cos(k)[:, None] * ax * right + np.sin(k)[:, None] * ay * down
            occluders[t] = [(polygon, colour)]
            if present[t]:
                d = points[t] - centre
                occluded[t] = (d @ right / ax) ** 2 + (d @ down / ay) ** 2 <= 1.0
    return occluded, occluders


def write_video(path: str | os.PathLike, video: SyntheticVideo, *, fps: float | None = None) -> tuple[str, str]:
    """Write a :class:`SyntheticVideo` with OpenCV and its ground truth as ``<stem>_gt.npz``.

    The codec follows the extension (:data:`aam.video.CODECS`): ``.mp4`` /
    ``.m4v`` / ``.mov`` use ``'mp4v'``, ``.avi`` and ``.mkv`` ``'MJPG'``
    (both available in the OpenCV wheels); another codec is tried if the
    first does not open. The file is opened again with ``cv2.VideoCapture``
    to check it.

    The ground truth file holds ``points`` (T, 68, 2) float64 with NaN where
    there is no face, ``face_present`` (T,) bool, ``fps``, ``image_size``
    (width, height) and ``jump_at``; it loads with ``allow_pickle=False``.

    Parameters
    ----------
    path : str or path-like
    video : SyntheticVideo
    fps : float, optional
        Default: ``video.fps`` (25).

    Returns
    -------
    video_path, gt_path : str

    Raises
    ------
    VideoError
        Unknown extension, no working codec, or the written file does not
        read back (an `ImageError`, as before).
    ParameterError
        The video or its ground-truth file cannot be written (a folder, under
        a file, a read-only folder), checked before any frame is.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     paths = write_video(f"{folder}/talk.avi", make_video(4, image_size=(64, 48)))
    ...     [os.path.basename(p) for p in paths]
    ['talk.avi', 'talk_gt.npz']
    """
    path = os.fspath(path)
    codecs_for(path)                    # the extension is checked before the other arguments
    if not isinstance(video, SyntheticVideo):
        raise SyntheticError(f"video: expected a SyntheticVideo, got {type(video).__name__}")
    try:
        rate = float(video.fps if fps is None else fps)
    except (TypeError, ValueError):
        rate = math.nan
    if not (rate > 0 and math.isfinite(rate)):
        raise SyntheticError(f"fps: expected a positive number, got {fps!r}")
    gt_path = output_file(f"{os.path.splitext(path)[0]}_gt.npz", name="path")   # both files, before writing
    w, h = video.image_size
    with VideoWriter(path, rate, size=(w, h)) as writer:
        for frame in video.frames:
            writer.write(frame)
    cap = cv2.VideoCapture(path)
    ok = cap.isOpened() and cap.read()[0]
    cap.release()
    if not ok:
        raise VideoError(f"{path}: the video was written but OpenCV cannot read it back")
    np.savez_compressed(gt_path, points=np.asarray(video.points, dtype=np.float64),
                        face_present=np.asarray(video.face_present, dtype=bool),
                        fps=np.float64(rate), image_size=np.array([w, h], dtype=np.int64),
                        jump_at=np.array(video.jump_at, dtype=np.int64))
    return path, gt_path


def _avi_chunks(data, start, end):
    """``(fourcc, offset, size)`` of every chunk of a RIFF file between `start` and `end`, lists descended into."""
    pos = start
    while pos + 8 <= end:
        fourcc, size = bytes(data[pos:pos + 4]), int.from_bytes(data[pos + 4:pos + 8], "little")
        if fourcc in (b"RIFF", b"LIST"):
            yield bytes(data[pos + 8:pos + 12]), pos, size
            yield from _avi_chunks(data, pos + 12, min(pos + 8 + size, end))
        else:
            yield fourcc, pos, size
        pos += 8 + size + (size & 1)


def damage_video(path: str | os.PathLike, out: str | os.PathLike, *, corrupt: Sequence[int] = (),
                 drop: Sequence[int] = (), truncate: float | None = None,
                 declare_frames: int | None = None) -> str:
    """Write a damaged copy of the AVI file `path` to `out`, for testing how video readers cope.

    Each kind of damage is one a real file suffers: frames whose bytes are
    garbage (the chunk is there, the decoder fails on it), frames whose
    chunks are gone (bytes cut out of the file: the container never delivers
    them, and its index no longer matches), a file cut short, and a header
    that declares another number of frames than the file holds.

    Parameters
    ----------
    path : str or path-like
        An AVI file (``.avi`` from :func:`write_video` or :class:`aam.video.VideoWriter`).
    out : str or path-like
        The damaged copy.
    corrupt : sequence of int
        0-based frames whose data is overwritten with zeros.
    drop : sequence of int
        0-based frames whose chunks are cut out of the file.
    truncate : float, optional
        Keep only this fraction (0 to 1) of the file's bytes.
    declare_frames : int, optional
        The frame count written into the headers.

    Returns
    -------
    str
        `out`.

    Raises
    ------
    SyntheticError
        `path` is not an AVI file, or a frame number or fraction is out of range.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     clip, _ = write_video(f"{folder}/clip.avi", make_video(6, image_size=(64, 48)))
    ...     bad = damage_video(clip, f"{folder}/bad.avi", corrupt=[2], declare_frames=9)
    ...     cap = cv2.VideoCapture(bad)
    ...     reads = [cap.read()[0] for _ in range(6)]
    ...     int(cap.get(cv2.CAP_PROP_FRAME_COUNT)), reads
    (9, [True, True, False, True, True, True])
    """
    path, out = os.fspath(path), os.fspath(out)
    with open(path, "rb") as f:
        data = bytearray(f.read())
    if data[:4] != b"RIFF" or data[8:12] != b"AVI ":
        raise SyntheticError(f"path: {path} is not an AVI file")
    chunks = list(_avi_chunks(data, 0, len(data)))
    frames = [(pos, size) for fourcc, pos, size in chunks if fourcc[2:] in (b"dc", b"db")]
    for name, numbers in (("corrupt", corrupt), ("drop", drop)):
        for i in numbers:
            if not 0 <= int(i) < len(frames):
                raise SyntheticError(f"{name}: frame {i} is not inside [0, {len(frames)})")
    if truncate is not None and not 0 <= truncate <= 1:
        raise SyntheticError(f"truncate: expected a fraction in [0, 1], got {truncate!r}")
    if declare_frames is not None:
        count = as_count(declare_frames, "declare_frames")
        if count >= 2 ** 32:
            raise SyntheticError(f"declare_frames: an AVI header holds at most {2 ** 32 - 1}, got {count}")
        count = count.to_bytes(4, "little")
        where = {b"avih": 16, b"strh": 32, b"dmlh": 0}      # dwTotalFrames, dwLength, dwTotalFrames
        for fourcc, pos, _ in chunks:
            if fourcc in where:
                data[pos + 8 + where[fourcc]:pos + 12 + where[fourcc]] = count
    for i in corrupt:
        pos, size = frames[int(i)]
        data[pos + 8:pos + 8 + size] = bytes(size)
    for i in sorted({int(i) for i in drop}, reverse=True):
        pos, size = frames[i]
        del data[pos:pos + 8 + size + (size & 1)]
    if truncate is not None:
        del data[int(len(data) * truncate):]
    with open(out, "wb") as f:
        f.write(data)
    return out
