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

Examples
--------
>>> from aam.synthetic import make_face
>>> image, points = make_face(0)
>>> image.shape, image.dtype, points.shape
((256, 256, 3), dtype('uint8'), (68, 2))
"""

import dataclasses
import math
import os
from collections.abc import Sequence

import cv2
import numpy as np

from ..errors import AAMError, ImageError, SyntheticError
from ..progress import progress as progress_bar
from ..validation import as_points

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


#: The 68-point iBUG / 300-W markup, 0-based ``range`` of each contour.
#: "right" and "left" are the subject's: the right eye is on the image's left.
IBUG_68_GROUPS = {
    "jaw": range(0, 17),
    "right_brow": range(17, 22),
    "left_brow": range(22, 27),
    "nose_bridge": range(27, 31),
    "lower_nose": range(31, 36),
    "right_eye": range(36, 42),
    "left_eye": range(42, 48),
    "outer_lips": range(48, 60),
    "inner_lips": range(60, 68),
}

_QUANTUM = 2.0 ** 20        # points are rounded to multiples of 1 / _QUANTUM
_Y_CENTRE = 0.27            # canonical y of the eye line above the face centre
_SUBROWS = 16               # vertical samples per pixel of the rasteriser


# ---------------------------------------------------------------------------
# parameters

@dataclasses.dataclass(frozen=True)
class Identity:
    """What makes a face that person's: proportions, feature sizes, colours.

    Lengths are in units of the face width (the distance between jaw points
    0 and 16); the defaults are the mean face.  Colours are BGR in [0, 255].

    Attributes
    ----------
    face_ratio : float
        Vertical stretch of the whole layout (height / width relative to the mean).
    jaw_length : float
        Eye line to chin.
    jaw_square : float
        Super-ellipse exponent of the jaw: 2 is an ellipse, larger is squarer.
    eye_spacing, eye_width : float
        Distance between the eye centres; corner-to-corner width of an eye.
    eye_height : float
        Open eye height as a fraction of its width.
    eye_tilt : float
        Degrees the outer corners are raised.
    brow_height, brow_arch, brow_thickness : float
        Eye line to the inner end of the brow's upper edge; height of its
        arch; thickness of the dark band below the landmarks (rendering only).
    nose_length, nose_width : float
        Eye line to the nose tip (point 30); alar width (points 31 - 35).
    mouth_width, mouth_drop : float
        Corner to corner; nose base to the mouth line.
    upper_lip, lower_lip : float
        Lip thicknesses at the centre.
    skin, hair, iris, lips : tuple of 3 floats
        BGR colours.
    contrast : float
        In (0, 1]: how strongly brows, lips, nose and eye shading stand out.
    """

    face_ratio: float = 1.0
    jaw_length: float = 0.70
    jaw_square: float = 2.5
    eye_spacing: float = 0.42
    eye_width: float = 0.205
    eye_height: float = 0.36
    eye_tilt: float = 1.0
    brow_height: float = 0.13
    brow_arch: float = 0.025
    brow_thickness: float = 0.042
    nose_length: float = 0.26
    nose_width: float = 0.205
    mouth_width: float = 0.38
    mouth_drop: float = 0.125
    upper_lip: float = 0.039
    lower_lip: float = 0.05
    skin: tuple = (125.0, 150.0, 195.0)
    hair: tuple = (35.0, 45.0, 60.0)
    iris: tuple = (45.0, 65.0, 95.0)
    lips: tuple = (100.0, 95.0, 175.0)
    contrast: float = 0.8


@dataclasses.dataclass(frozen=True)
class Expression:
    """A facial expression; the defaults are neutral.

    Attributes
    ----------
    mouth_open : float
        0 closed (inner lips touch) to 1 wide open.
    smile : float
        Mouth-corner raise: negative frowns, 1 is a broad smile.
    brow_raise : float
        Negative lowers the brows, 1 is surprise.
    eye_open : float
        0 closed (blink), 1 normal, above 1 wide.
    """

    mouth_open: float = 0.0
    smile: float = 0.0
    brow_raise: float = 0.0
    eye_open: float = 1.0


@dataclasses.dataclass(frozen=True)
class Pose:
    """A similarity placing the canonical face in the image.

    ``p_image = scale * R(angle) @ p_canonical + (tx, ty)``, where the
    canonical face is 1 unit wide and centred near the origin.

    Attributes
    ----------
    angle : float
        Degrees, counter-clockwise as seen on screen (OpenCV's convention,
        as ``cv2.getRotationMatrix2D``).
    scale : float
        Face width in pixels.
    tx, ty : float
        Image position of the canonical origin (roughly the face centre).
    """

    angle: float = 0.0
    scale: float = 1.0
    tx: float = 0.0
    ty: float = 0.0


def _as_rng(rng):
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (bool, np.bool_)):
        raise SyntheticError(f"rng: expected an int seed or a numpy Generator, got {rng!r}")
    try:
        return np.random.default_rng(rng)
    except (TypeError, ValueError) as exc:
        raise SyntheticError(f"rng: expected an int seed or a numpy Generator ({exc})") from None


def _child_rngs(rng, n):
    """`n` independent generators drawn from `rng` (always the same number of draws)."""
    seeds = rng.integers(0, 2 ** 63, size=n)
    return [np.random.default_rng(int(s)) for s in seeds]


def _as_size(image_size, name="image_size"):
    try:
        w, h = (int(v) for v in image_size)
        ok = all(float(v) == int(v) for v in image_size)
    except (TypeError, ValueError):
        raise SyntheticError(f"{name}: expected (width, height), got {image_size!r}") from None
    if not ok or w < 16 or h < 16:
        raise SyntheticError(f"{name}: expected two integers >= 16 (width, height), got {image_size!r}")
    return w, h


def _check_type(value, cls, name):
    if value is None:
        return cls()
    if isinstance(value, dict):
        return cls(**value)
    if not isinstance(value, cls):
        raise SyntheticError(f"{name}: expected a {cls.__name__} or a dict, got {type(value).__name__}")
    return value


def sample_identity(rng=None):
    """Draw a random :class:`Identity`.

    Every proportion is drawn independently and uniformly in a plausible
    range, so a PCA of many faces finds many modes; the colours follow a
    skin tone from dark to light, a hair tone and an iris colour.

    Parameters
    ----------
    rng : int, numpy.random.Generator or None
        Seed or generator (None: fresh entropy).

    Returns
    -------
    Identity

    Examples
    --------
    >>> ident = sample_identity(3)
    >>> 0.3 < ident.mouth_width < 0.45
    True
    """
    rng = _as_rng(rng)
    u = rng.uniform
    geometry = dict(
        face_ratio=u(0.92, 1.08),
        jaw_length=u(0.64, 0.78),
        jaw_square=u(2.0, 3.2),
        eye_spacing=u(0.38, 0.46),
        eye_width=u(0.18, 0.23),
        eye_height=u(0.30, 0.42),
        eye_tilt=u(-3.0, 5.0),
        brow_height=u(0.105, 0.155),
        brow_arch=u(0.005, 0.045),
        brow_thickness=u(0.03, 0.055),
        nose_length=u(0.22, 0.30),
        nose_width=u(0.17, 0.24),
        mouth_width=u(0.32, 0.44),
        mouth_drop=u(0.10, 0.15),
        upper_lip=u(0.028, 0.05),
        lower_lip=u(0.036, 0.064),
    )
    tone = u(0.0, 1.0)
    dark, light = np.array([62.0, 88.0, 128.0]), np.array([168.0, 192.0, 232.0])
    skin = dark + tone * (light - dark) + u(-8.0, 8.0, 3)
    hair_tone = u(0.0, 1.0) ** 2
    hair = np.array([22.0, 24.0, 30.0]) + hair_tone * np.array([60.0, 95.0, 135.0]) + u(-5.0, 5.0, 3)
    palette = np.array([[40.0, 60.0, 95.0], [28.0, 32.0, 42.0], [130.0, 105.0, 70.0],
                        [75.0, 110.0, 80.0], [70.0, 100.0, 120.0]])
    iris = palette[rng.integers(0, len(palette))] + u(-8.0, 8.0, 3)
    lips = skin * np.array([0.66, 0.56, 0.90]) + np.array([10.0, 0.0, 15.0]) + u(-6.0, 6.0, 3)
    contrast = u(0.6, 1.0)
    as_t = lambda a: tuple(float(v) for v in np.clip(a, 0.0, 255.0))  # noqa: E731
    return Identity(**{k: float(v) for k, v in geometry.items()}, skin=as_t(skin), hair=as_t(hair),
                    iris=as_t(iris), lips=as_t(lips), contrast=float(contrast))


def sample_expression(rng=None):
    """Draw a random :class:`Expression` for a still image.

    Parameters
    ----------
    rng : int, numpy.random.Generator or None

    Returns
    -------
    Expression
        The mouth is closed in about 40 % of faces, otherwise open by a
        random amount (mostly a little); the eyes are never closed.

    Examples
    --------
    >>> sample_expression(0).eye_open > 0.5
    True
    """
    rng = _as_rng(rng)
    closed, amount = rng.uniform(), rng.uniform()
    return Expression(
        mouth_open=0.0 if closed < 0.4 else float(amount ** 1.5),
        smile=float(rng.uniform(-0.4, 1.0)),
        brow_raise=float(rng.uniform(-0.6, 1.0)),
        eye_open=float(rng.uniform(0.6, 1.15)),
    )


# Half extents (in face widths) bounding the landmarks of any sampled face
# around the canonical origin, for keeping them inside the image.
_HALF_W, _HALF_H = 0.52, 0.66


def _rotated_half_extent(angle):
    c, s = abs(math.cos(math.radians(angle))), abs(math.sin(math.radians(angle)))
    return c * _HALF_W + s * _HALF_H, s * _HALF_W + c * _HALF_H


def sample_pose(rng=None, image_size=(256, 256), face_size=(0.43, 0.58), max_angle=15.0, margin=0.03):
    """Draw a random :class:`Pose` keeping the landmarks inside the image.

    Parameters
    ----------
    rng : int, numpy.random.Generator or None
    image_size : (width, height)
    face_size : (float, float)
        Range of the face width as a fraction of ``min(width, height)``
        (110 - 148 px in a 256 x 256 image).
    max_angle : float
        The in-plane rotation is uniform in ``[-max_angle, max_angle]`` degrees.
    margin : float
        Minimum distance of the landmarks from the border, as a fraction of
        ``min(width, height)``.

    Returns
    -------
    Pose

    Examples
    --------
    >>> pose = sample_pose(0, (256, 256))
    >>> 110 <= pose.scale <= 149
    True
    """
    rng = _as_rng(rng)
    w, h = _as_size(image_size)
    lo, hi = face_size
    side = min(w, h)
    scale = rng.uniform(lo, hi) * side
    angle = rng.uniform(-max_angle, max_angle)
    hx, hy = _rotated_half_extent(angle)
    m = margin * side + 1.0
    fx, fy = rng.uniform(), rng.uniform()

    def place(extent, length, f):
        a, b = extent * scale + m, length - 1 - extent * scale - m
        return (a + f * (b - a)) if b > a else (length - 1) / 2.0

    return Pose(angle=float(angle), scale=float(scale), tx=float(place(hx, w, fx)), ty=float(place(hy, h, fy)))


# ---------------------------------------------------------------------------
# geometry

def _jaw(ident, drop):
    """Points 0-16: the lower half of a super-ellipse, equally spaced in arc length."""
    a, b, n = 0.5, ident.jaw_length - 0.02, ident.jaw_square
    top = 0.02

    def at(theta):      # theta from pi (point 0) to pi/2 (chin)
        c, s = math.cos(theta), math.sin(theta)
        return -a * abs(c) ** (2.0 / n), top + b * abs(s) ** (2.0 / n)

    thetas = np.array([math.pi - 0.5 * math.pi * k / 256 for k in range(257)])
    dense = np.array([at(t) for t in thetas.tolist()])
    arc = np.concatenate([[0.0], np.cumsum(np.sqrt(((dense[1:] - dense[:-1]) ** 2).sum(axis=1)))])
    picks = np.interp(arc[-1] * np.arange(9) / 8.0, arc, thetas)
    picks[0], picks[8] = math.pi, 0.5 * math.pi
    half = np.array([at(t) for t in picks.tolist()])
    half[8, 0] = 0.0
    s2 = np.array([math.sin(t) ** 2 for t in picks.tolist()])
    half[:, 1] += drop * s2
    return np.concatenate([half, half[7::-1] * np.array([-1.0, 1.0])])


def _right_brow(ident, raise_):
    """Points 22-26 (image right), inner to outer, on the brow's upper edge."""
    cx, ew = ident.eye_spacing / 2.0, ident.eye_width
    t = np.linspace(0.0, 1.0, 5)
    x = cx - 0.5 * ew + t * 1.15 * ew
    peak = 1.0 - ((t - 0.55) / 0.55) ** 2
    y = -ident.brow_height - ident.brow_arch * peak + 0.025 * t ** 2
    y = y - 0.04 * raise_ * (1.0 - 0.3 * t)
    return np.stack([x, y], axis=1)


def _right_eye(ident, openness):
    """Points 42-47 (image right): inner corner, upper lid x2, outer corner, lower lid x2."""
    ew = ident.eye_width
    eh = ident.eye_height * ew
    low = 0.42 * eh * (0.3 + 0.7 * openness)
    up = -0.58 * eh * openness + 0.126 * eh * max(1.0 - openness, 0.0)   # meets the lower lid at 0
    rel = np.array([[-ew / 2, 0.0], [-ew / 6, up], [ew / 6, up],
                    [ew / 2, 0.0], [ew / 6, low], [-ew / 6, low]])
    th = math.radians(ident.eye_tilt)
    c, s = math.cos(th), math.sin(th)
    rot = np.stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]], axis=1)
    return rot + np.array([ident.eye_spacing / 2.0, 0.0])


def _nose(ident):
    """Points 27-35."""
    tip = ident.nose_length
    bridge = np.stack([np.zeros(4), -0.05 + (tip + 0.05) * np.arange(4) / 3.0], axis=1)
    nw = ident.nose_width
    base = np.array([[-nw / 2, tip + 0.012], [-nw * 0.23, tip + 0.038], [0.0, tip + 0.048],
                     [nw * 0.23, tip + 0.038], [nw / 2, tip + 0.012]])
    return np.concatenate([bridge, base])


def _mouth(ident, expr):
    """Points 48-67 (outer lips, inner lips) and how far the open mouth drops the chin."""
    mw, ul, ll = ident.mouth_width, ident.upper_lip, ident.lower_lip
    g = 0.13 * max(expr.mouth_open, 0.0)
    wi = 0.40 * mw                      # inner half-width

    def gap(x):
        r = np.clip(np.abs(x) / wi, 0.0, 1.0)
        return g * np.sqrt(1.0 - r * r)

    ox = mw * np.array([-0.5, -0.32, -0.13, 0.0, 0.13, 0.32, 0.5])
    oy = -ul * np.array([0.0, 0.75, 1.0, 0.82, 1.0, 0.75, 0.0])
    lx = mw * np.array([0.32, 0.13, 0.0, -0.13, -0.32])
    ly = ll * np.array([0.75, 0.97, 1.0, 0.97, 0.75]) + gap(lx)
    ix = np.array([-wi, -0.17 * mw, 0.0, 0.17 * mw, wi])
    iy = -ul * np.array([0.0, 0.12, 0.08, 0.12, 0.0])
    jx = np.array([0.17 * mw, 0.0, -0.17 * mw])
    jy = -ul * np.array([0.12, 0.08, 0.12]) + gap(jx)
    x = np.concatenate([ox, lx, ix, jx])
    y = np.concatenate([oy, ly, iy, jy])
    upper = np.zeros(20, dtype=bool)
    upper[[0, 1, 2, 3, 4, 5, 6, 12, 13, 14, 15, 16]] = True
    y = y - 0.1 * g * upper
    r = (2.0 * x / mw) ** 2
    y = y - 0.045 * expr.smile * r
    x = x + 0.025 * expr.smile * np.sign(x) * r
    y = y + ident.nose_length + 0.048 + ident.mouth_drop
    return np.stack([x, y], axis=1), 0.45 * g


def _canonical(ident, expr):
    mouth, drop = _mouth(ident, expr)
    rbrow = _right_brow(ident, expr.brow_raise)
    reye = _right_eye(ident, max(expr.eye_open, 0.0))
    flip = np.array([-1.0, 1.0])
    pts = np.empty((68, 2))
    pts[0:17] = _jaw(ident, drop)
    pts[17:22] = rbrow[::-1] * flip
    pts[22:27] = rbrow
    pts[27:36] = _nose(ident)
    pts[36:42] = reye[[3, 2, 1, 0, 5, 4]] * flip
    pts[42:48] = reye
    pts[48:68] = mouth
    pts[:, 1] = pts[:, 1] * ident.face_ratio - _Y_CENTRE
    return pts


def face_shape(identity=None, expression=None, pose=None):
    """The 68 landmarks of a face: pure geometry, no randomness.

    Parameters
    ----------
    identity : Identity or dict, optional
        Default: the mean face.
    expression : Expression or dict, optional
        Default: neutral.
    pose : Pose or dict, optional
        Default: the canonical frame (1 unit wide, centred on the origin).

    Returns
    -------
    (68, 2) float64 ndarray
        ``(x, y)`` in iBUG / 300-W order, rounded to multiples of 2**-20.

    Examples
    --------
    >>> p = face_shape()
    >>> float(p[16, 0] - p[0, 0])
    1.0
    >>> p = face_shape(pose=Pose(angle=0.0, scale=120.0, tx=128.0, ty=128.0))
    >>> round(float(p[16, 0] - p[0, 0]), 6)
    120.0
    """
    ident = _check_type(identity, Identity, "identity")
    expr = _check_type(expression, Expression, "expression")
    pose = _check_type(pose, Pose, "pose")
    pts = _canonical(ident, expr)
    th = math.radians(pose.angle)
    c, s = pose.scale * math.cos(th), pose.scale * math.sin(th)
    out = np.stack([c * pts[:, 0] + s * pts[:, 1] + pose.tx,
                    -s * pts[:, 0] + c * pts[:, 1] + pose.ty], axis=1)
    return np.round(out * _QUANTUM) / _QUANTUM


# ---------------------------------------------------------------------------
# rasterising

def _spline(points, n=8, closed=False):
    """Centripetal Catmull-Rom curve through `points` (passing exactly through them)."""
    p = np.asarray(points, dtype=np.float64)
    if closed:
        ext = np.concatenate([p[-1:], p, p[:2]])
    else:
        ext = np.concatenate([2 * p[:1] - p[1:2], p, 2 * p[-1:] - p[-2:-1]])
    p0, p1, p2, p3 = ext[:-3], ext[1:-2], ext[2:-1], ext[3:]

    def knot(a, b):
        return np.maximum(np.sqrt(np.sqrt(((b - a) ** 2).sum(axis=1))), 1e-6)[:, None, None]

    t0 = np.zeros_like(knot(p0, p1))
    t1 = t0 + knot(p0, p1)
    t2 = t1 + knot(p1, p2)
    t3 = t2 + knot(p2, p3)
    t = t1 + (t2 - t1) * (np.arange(n) / n)[None, :, None]
    P0, P1, P2, P3 = (q[:, None, :] for q in (p0, p1, p2, p3))
    a1 = ((t1 - t) * P0 + (t - t0) * P1) / (t1 - t0)
    a2 = ((t2 - t) * P1 + (t - t1) * P2) / (t2 - t1)
    a3 = ((t3 - t) * P2 + (t - t2) * P3) / (t3 - t2)
    b1 = ((t2 - t) * a1 + (t - t0) * a2) / (t2 - t0)
    b2 = ((t3 - t) * a2 + (t - t1) * a3) / (t3 - t1)
    c = ((t2 - t) * b1 + (t - t1) * b2) / (t2 - t1)
    c[:, 0, :] = p1
    c = c.reshape(-1, 2)
    return c if closed else np.concatenate([c, p[-1:]])


def _normals(curve):
    """Unit normals ``(-ty, tx)`` of a polyline (pointing inwards on a clockwise-on-screen loop)."""
    t = np.gradient(curve, axis=0)
    t /= np.maximum(np.sqrt((t ** 2).sum(axis=1)), 1e-12)[:, None]
    return np.stack([-t[:, 1], t[:, 0]], axis=1)


def _ribbon(curve, inside, outside):
    """Polygon between ``curve + inside * n`` and ``curve - outside * n`` (per-point widths)."""
    n = _normals(curve)
    a = curve + np.asarray(inside, dtype=np.float64).reshape(-1, 1) * n
    b = curve - np.asarray(outside, dtype=np.float64).reshape(-1, 1) * n
    return np.concatenate([a, b[::-1]])


def _ellipse(centre, ax, ay, u, n=40):
    """Polygon of an ellipse with semi-axes `ax` along unit vector `u` and `ay` across."""
    t = 2.0 * np.pi * np.arange(n) / n
    v = np.array([-u[1], u[0]])
    return centre + np.cos(t)[:, None] * ax * u + np.sin(t)[:, None] * ay * v


def _box(polys, width, height, pad=1.0):
    allp = np.concatenate(polys)
    x0 = max(int(math.floor(allp[:, 0].min() - pad)), 0)
    y0 = max(int(math.floor(allp[:, 1].min() - pad)), 0)
    x1 = min(int(math.ceil(allp[:, 0].max() + pad)) + 1, width)
    y1 = min(int(math.ceil(allp[:, 1].max() + pad)) + 1, height)
    if x1 <= x0 or y1 <= y0:
        return None
    return x0, y0, x1 - x0, y1 - y0


def _coverage(polys, box, sy=_SUBROWS):
    """Area coverage in [0, 1] of the union of closed polygons over the pixels of `box`.

    Exact along x (each span's end is integrated over its pixel) and sampled
    at `sy` rows per pixel along y.  Pixel ``i`` covers ``[i - 0.5, i + 0.5]``.

    Each crossing of an edge with a sub-row adds ``dir * G(x)`` to that row,
    where ``G(x)_i = clamp(x - i + 0.5, 0, 1)`` is the part of pixel ``i``
    left of ``x`` and ``dir`` is +-1 by the edge's direction: the integral of
    the winding number over the pixel.  ``G`` is a step plus one fraction,
    so it is written as three entries of a difference array and summed up by
    one cumulative sum.
    """
    x0, y0, w, h = box
    rows = h * sy
    starts, ends = [], []
    for poly in polys:
        p = np.asarray(poly, dtype=np.float64)
        q = np.concatenate([p[1:], p[:1]])
        if np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]) < 0:     # one orientation for all
            p, q = q[::-1], p[::-1]
        starts.append(p)
        ends.append(q)
    p, q = np.concatenate(starts), np.concatenate(ends)
    ka = (p[:, 1] - (y0 - 0.5)) * sy - 0.5            # sub-row coordinate of each vertex
    kb = (q[:, 1] - (y0 - 0.5)) * sy - 0.5
    k0 = np.minimum(np.maximum(np.ceil(np.minimum(ka, kb)), 0), rows).astype(np.int64)
    k1 = np.minimum(np.maximum(np.ceil(np.maximum(ka, kb)), 0), rows).astype(np.int64)
    cnt = k1 - k0
    keep = np.flatnonzero(cnt > 0)
    if keep.size == 0:
        return np.zeros((h, w), dtype=np.float32)
    cnt = cnt[keep]
    e = np.repeat(keep, cnt)
    k = np.arange(e.size) + np.repeat(k0[keep] - (np.cumsum(cnt) - cnt), cnt)
    f = (k - ka[e]) / (kb[e] - ka[e])
    x = p[e, 0] + f * (q[e, 0] - p[e, 0]) - (x0 - 0.5)
    d = np.where(kb[e] > ka[e], 1.0 / sy, -1.0 / sy)
    stride = w + 2
    col = np.floor(x)
    frac = x - col
    col = np.minimum(np.maximum(col, -1), w).astype(np.int64)
    base = (k // sy) * stride                         # sub-rows of a pixel row add up
    ok = col >= 0
    mid = ok & (col < w)
    idx = np.concatenate([base[ok], base[mid] + col[mid], base[mid] + col[mid] + 1])
    wts = np.concatenate([d[ok], d[mid] * (frac[mid] - 1.0), -d[mid] * frac[mid]])
    acc = np.bincount(idx, wts, minlength=h * stride)
    cov = np.abs(np.cumsum(acc.reshape(h, stride), axis=1)[:, :w])
    return np.minimum(cov, 1.0).astype(np.float32)


class _Canvas:
    """A float32 BGR image with painting helpers working in small regions."""

    def __init__(self, image):
        self.img = image
        self.h, self.w = image.shape[:2]

    def mask(self, polys, pad=1.0, soft=0.0, exact=True):
        """Coverage of `polys` in their bounding box, optionally blurred by `soft` pixels.

        ``exact=False`` uses OpenCV's anti-aliased fill (edges within about
        a quarter pixel): for shading that is blurred anyway and for layers
        whose edges are not landmarks.
        """
        polys = [np.asarray(p, dtype=np.float64) for p in polys]
        box = _box(polys, self.w, self.h, pad + 3.0 * soft)
        if box is None:
            return None, None
        if exact:
            m = _coverage(polys, box)
        else:
            x0, y0, w, h = box
            m8 = np.zeros((h, w), dtype=np.uint8)
            fixed = [np.round((p - (x0, y0)) * 16.0).astype(np.int32) for p in polys]
            cv2.fillPoly(m8, fixed, 255, cv2.LINE_AA, 4)
            m = m8.astype(np.float32) * np.float32(1.0 / 255.0)
        if soft > 0:
            m = cv2.GaussianBlur(m, (0, 0), soft)
        return box, m

    def blend(self, box, m, color, alpha=1.0):
        x0, y0, w, h = box
        roi = self.img[y0:y0 + h, x0:x0 + w]
        a = (m * alpha)[:, :, None]
        roi += a * (np.asarray(color, dtype=np.float32) - roi)

    def paint(self, polys, color, alpha=1.0, soft=0.0, exact=True):
        box, m = self.mask(polys, soft=soft, exact=exact)
        if box is not None:
            self.blend(box, m, color, alpha)
        return box, m


# ---------------------------------------------------------------------------
# rendering

def _paint_face(canvas, pts, ident, head=True, clothes=(90.0, 70.0, 60.0)):
    """Paint a face whose landmarks are `pts` onto `canvas` (float32 BGR).

    Sizes are relative to the face width ``s = |p16 - p0|`` and directions
    to the face frame ``u`` (point 0 to point 16) and ``v`` (down), so the
    picture follows the landmarks wherever they are.
    """
    skin = np.array(ident.skin, dtype=np.float32)
    k = float(np.clip(ident.contrast, 0.05, 1.0))
    p0, p16 = pts[0], pts[16]
    s = float(np.hypot(*(p16 - p0)))            # face width in pixels
    if not s > 1.0:
        return
    u = (p16 - p0) / s
    v = np.array([-u[1], u[0]])                 # "down" in the face frame
    c = 0.5 * (p0 + p16)
    paint = canvas.paint

    # behind the face: hair, neck and shoulders, ears
    brow_up = max(float(np.max(-(pts[17:27] - c) @ v)), 0.0)
    fb = max(0.5 * ident.face_ratio * s, brow_up + 0.12 * s)      # forehead height above c
    if head:
        t = np.linspace(0.0, np.pi, 41)
        cap = (c + 0.06 * s * v + np.cos(t)[:, None] * (0.6 * s) * u
               - np.sin(t)[:, None] * (fb + 0.16 * s) * v)
        paint([cap], ident.hair, soft=0.012 * s, exact=False)
        top = c + 0.25 * s * v
        chin = float((pts[8] - c) @ v)
        sh = c + (chin + 0.3 * s) * v                              # where the shoulders start
        neck_poly = np.array([top - 0.27 * s * u, top + 0.27 * s * u, sh + 0.3 * s * u,
                              sh + 0.33 * s * u + 0.3 * s * v, sh - 0.33 * s * u + 0.3 * s * v,
                              sh - 0.3 * s * u])
        paint([neck_poly], skin * 0.6, soft=0.01 * s, exact=False)
        t = np.linspace(0.0, np.pi, 21)
        collar = sh + 0.08 * s * v + np.cos(t)[:, None] * (0.3 * s) * u + np.sin(t)[:, None] * (0.12 * s) * v
        shirt = np.concatenate([collar, [sh - 1.0 * s * u + 0.27 * s * v, sh - 1.1 * s * u + 3.0 * s * v,
                                         sh + 1.1 * s * u + 3.0 * s * v, sh + 1.0 * s * u + 0.27 * s * v]])
        paint([shirt], clothes, soft=0.01 * s, exact=False)
        ears = [_ellipse(c + side * 0.49 * s * u + 0.1 * s * v, 0.06 * s, 0.12 * s, u, n=32) for side in (-1, 1)]
        paint(ears, skin * 0.82, exact=False)

    # skin: jaw spline through points 0-16, closed by an elliptical forehead arc,
    # shaded darker towards the outline
    t = np.linspace(0.0, np.pi, 41)[1:-1]
    forehead = c + np.cos(t)[:, None] * (0.5 * s) * u - np.sin(t)[:, None] * fb * v
    skin_poly = np.concatenate([_spline(pts[0:17], n=6), forehead])
    box, m = canvas.mask([skin_poly])
    if box is not None:
        dist = cv2.distanceTransform((m > 0.5).astype(np.uint8), cv2.DIST_L2, 5)
        shade = 1.0 - 0.2 * np.exp(dist * np.float32(-1.0 / (0.07 * s)))
        x0, y0, w, h = box
        roi = canvas.img[y0:y0 + h, x0:x0 + w]
        roi += m[:, :, None] * (shade[:, :, None] * skin - roi)
    cheeks = [_ellipse(c + side * 0.27 * s * u + 0.32 * s * v, 0.09 * s, 0.07 * s, u, n=24) for side in (-1, 1)]
    paint(cheeks, skin * np.array([0.92, 0.88, 1.05], dtype=np.float32), alpha=0.5, soft=0.05 * s, exact=False)

    # brows: a band below the landmark curve (their upper edge), thinner at the tail
    brow_color = skin + 0.9 * k * (np.array(ident.hair, dtype=np.float32) * 0.75 - skin)
    th = ident.brow_thickness * s
    bands = []
    for idx in ([21, 20, 19, 18, 17], [22, 23, 24, 25, 26]):      # inner to outer
        curve = _spline(pts[idx], n=6)
        tt = np.linspace(0.0, 1.0, len(curve))
        width = th * (1.0 - 0.55 * tt ** 1.5)
        width[0] *= 0.7
        width[-1] *= 0.5
        n = _normals(curve)
        down = 1.0 if float(np.mean(n @ v)) > 0 else -1.0
        bands.append(np.concatenate([curve, (curve + down * width[:, None] * n)[::-1]]))
    paint(bands, brow_color, soft=0.004 * s)

    # eyes: socket shadow, lid crease, sclera, iris and pupil (clipped by the lids),
    # glint, lash line just outside the upper lid, a faint line below the lower lid
    eyes = [pts[36:42], pts[42:48]]
    ews = [float(np.hypot(*(e[3] - e[0]))) for e in eyes]
    centres = [e.mean(axis=0) for e in eyes]
    uppers = [_spline(e[[0, 1, 2, 3]], n=8) for e in eyes]
    lowers = [_spline(e[[3, 4, 5, 0]], n=8) for e in eyes]
    paint([_ellipse(cc - 0.08 * ew * v, 0.72 * ew, 0.5 * ew, u, n=32) for cc, ew in zip(centres, ews)],
          skin * 0.78, alpha=0.4 * k, soft=0.12 * max(ews), exact=False)
    paint([_ribbon(up, -0.16 * ew, 0.3 * ew) for up, ew in zip(uppers, ews)], skin * 0.72,
          alpha=0.45 * k, soft=0.035 * max(ews), exact=False)
    outlines = [np.concatenate([up[:-1], lo[:-1]]) for up, lo in zip(uppers, lowers)]
    box, eye_mask = paint(outlines, (214.0, 222.0, 230.0))
    if box is not None:
        rs = [0.25 * ew for ew in ews]
        iris_m = _coverage([_ellipse(cc, r, r, u, n=48) for cc, r in zip(centres, rs)], box)
        canvas.blend(box, iris_m * eye_mask, ident.iris)
        pupil_m = _coverage([_ellipse(cc, 0.42 * r, 0.42 * r, u, n=32) for cc, r in zip(centres, rs)], box)
        canvas.blend(box, pupil_m * eye_mask, (18.0, 16.0, 20.0))
        glint_m = _coverage([_ellipse(cc + 0.4 * r * (u - v), 0.13 * r, 0.13 * r, u, n=16)
                             for cc, r in zip(centres, rs)], box)
        canvas.blend(box, glint_m * eye_mask, (235.0, 238.0, 240.0), alpha=0.7)
    dark = np.array([24.0, 20.0, 26.0], dtype=np.float32)
    lashes = []
    for up, ew in zip(uppers, ews):
        tt = np.linspace(0.0, 1.0, len(up))
        lashes.append(_ribbon(up, 0.0, 0.05 * ew * (0.35 + 0.65 * np.sin(np.pi * tt) ** 0.6)))
    paint(lashes, dark + 0.35 * (1.0 - k) * (skin - dark))
    lids = []
    for lo, ew in zip(lowers, ews):
        tt = np.linspace(0.0, 1.0, len(lo))
        lids.append(_ribbon(lo, 0.0, 0.025 * ew * (0.3 + 0.7 * np.sin(np.pi * tt))))
    paint(lids, skin * 0.55, alpha=0.6 * k, exact=False)

    # nose: bridge side shading, alar wings, shadow under the base, the base line
    # through points 31-35, nostrils, a highlight on the tip
    nw = float(np.hypot(*(pts[35] - pts[31])))
    sides, wings = [], []
    for side, base in ((-1.0, pts[31]), (1.0, pts[35])):
        start = pts[27] + side * 0.065 * s * u
        end = pts[30] + side * 0.34 * nw * u - 0.03 * s * v
        line = start + np.linspace(0.0, 1.0, 8)[:, None] * (end - start)
        sides.append(_ribbon(line, 0.013 * s, 0.013 * s))
        wing = _spline(np.array([base, base + side * 0.018 * s * u - 0.045 * s * v,
                                 base - side * 0.035 * s * u - 0.085 * s * v]), n=8)
        wings.append(_ribbon(wing, 0.006 * s, 0.006 * s))
    paint(sides, skin * 0.82, alpha=0.6 * k, soft=0.015 * s, exact=False)
    nose_dark = skin * (1.0 - 0.5 * k)
    paint(wings, nose_dark, alpha=0.7, soft=0.006 * s, exact=False)
    base = _spline(pts[31:36], n=8)
    paint([_ribbon(base, 0.05 * s, -0.004 * s)], skin * 0.8, alpha=0.5 * k, soft=0.015 * s, exact=False)
    paint([_ribbon(base, 0.009 * s, 0.006 * s)], nose_dark, soft=0.004 * s)
    nostrils = [_ellipse(0.45 * pts[a] + 0.55 * pts[b] - 0.02 * s * v, 0.032 * s, 0.014 * s, u, n=24)
                for a, b in ((31, 32), (35, 34))]
    paint(nostrils, skin * 0.3, alpha=0.85 * k, soft=0.004 * s, exact=False)
    paint([_ellipse(pts[30] - 0.015 * s * v, 0.035 * s, 0.03 * s, u, n=24)],
          np.minimum(skin * 1.15, 255.0), alpha=0.5, soft=0.02 * s, exact=False)

    # mouth: the whole outer outline as upper lip, the lower lip over it, the dark
    # interior between the inner lip lines, and the seam along the upper inner line
    lips = skin + k * (np.array(ident.lips, dtype=np.float32) - skin)
    outer_up = _spline(pts[48:55], n=6)
    outer_low = _spline(pts[[54, 55, 56, 57, 58, 59, 48]], n=6)
    inner_up = _spline(pts[60:65], n=6)
    inner_low = _spline(pts[[64, 65, 66, 67, 60]], n=6)
    paint([np.concatenate([outer_up, outer_low[1:-1]])], lips * 0.9, soft=0.003 * s)
    paint([np.concatenate([outer_low, inner_low[::-1]])], lips, soft=0.003 * s)
    paint([np.concatenate([inner_up[:-1], inner_low[:-1]])], (36.0, 26.0, 50.0))
    paint([_ribbon(inner_up, 0.004 * s, 0.004 * s)], lips * 0.42, soft=0.003 * s)


def _muted(rng, lo=30.0, hi=225.0, chroma=55.0):
    """A random BGR colour: a grey level plus a moderate tint."""
    return np.clip(rng.uniform(lo, hi) + rng.uniform(-chroma, chroma, 3), 0.0, 255.0)


def _background(rng, width, height, clutter=True):
    """A float32 BGR background: blurred random shapes over a smooth colour field, or a flat colour."""
    base = _muted(rng, 50.0, 200.0, 30.0)
    if not clutter:
        return np.broadcast_to(base.astype(np.float32), (height, width, 3)).copy()
    field = rng.uniform(-45.0, 45.0, (3, 3, 3)) + base
    img = cv2.resize(np.clip(field, 0, 255).astype(np.float32), (width, height),
                     interpolation=cv2.INTER_CUBIC)
    img = np.clip(img, 0, 255).astype(np.uint8)
    side = min(width, height)
    for _ in range(int(rng.integers(18, 34))):
        kind = int(rng.integers(0, 4))
        color = tuple(float(v) for v in _muted(rng))
        cx, cy = int(rng.integers(0, width)), int(rng.integers(0, height))
        size = int(rng.uniform(0.03, 0.25) * side) + 2
        thick = -1 if rng.uniform() < 0.6 else int(rng.integers(2, 7))
        if kind == 0:
            cv2.circle(img, (cx, cy), size, color, thick)
        elif kind == 1:
            ang = float(rng.uniform(0.0, 180.0))
            cv2.ellipse(img, (cx, cy), (size, max(size // 3, 2)), ang, 0.0, 360.0, color, thick)
        elif kind == 2:
            dx, dy = int(rng.integers(2, 2 * size)), int(rng.integers(2, 2 * size))
            cv2.rectangle(img, (cx, cy), (cx + dx, cy + dy), color, thick)
        else:
            ex, ey = int(rng.integers(0, width)), int(rng.integers(0, height))
            cv2.line(img, (cx, cy), (ex, ey), color, int(rng.integers(2, 8)))
    sigma = float(rng.uniform(1.0, 2.5))
    return cv2.GaussianBlur(img, (0, 0), sigma).astype(np.float32)


def _lighting(rng, width, height, enabled=True):
    """A linear gain field (H, W) and a bias; always draws the same numbers from `rng`."""
    phi, strength, bias = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(0.15, 0.45), rng.uniform(-18.0, 18.0)
    if not enabled:
        return None
    x = (np.arange(width, dtype=np.float32) - 0.5 * (width - 1)) * np.float32(math.cos(phi))
    y = (np.arange(height, dtype=np.float32) - 0.5 * (height - 1)) * np.float32(math.sin(phi))
    gain = 1.0 + np.float32(strength / max(width, height)) * (y[:, None] + x[None, :])
    return gain.astype(np.float32), np.float32(bias)


_NORMAL_TABLE = []


def _gaussian_noise(rng, shape):
    """Standard normal float32 noise, fast: the quantiles of 65536 equal-probability bins,
    picked by random 16-bit integers (tails cut at about 4.3 sigma)."""
    if not _NORMAL_TABLE:
        from statistics import NormalDist
        inv = NormalDist().inv_cdf
        _NORMAL_TABLE.append(np.array([inv((i + 0.5) / 65536.0) for i in range(65536)], dtype=np.float32))
    return _NORMAL_TABLE[0][rng.integers(0, 65536, size=shape, dtype=np.uint16)]


def _finish(img, light, noise_sigma, noise_rng, blur_sigma):
    if blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
    if light is not None:
        gain, bias = light
        img = img * gain[:, :, None] + bias
    if noise_sigma > 0:
        img = img + _gaussian_noise(noise_rng, img.shape) * np.float32(noise_sigma)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def _render(points, ident, background, light, noise_sigma, noise_rng, blur_sigma, head, clothes):
    canvas = _Canvas(background.copy())
    if points is not None:
        _paint_face(canvas, points, ident, head=head, clothes=clothes)
    return _finish(canvas.img, light, noise_sigma, noise_rng, blur_sigma)


def _check_sigma(value, name):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SyntheticError(f"{name}: expected a number, got {value!r}") from None
    if not (v >= 0 and math.isfinite(v)):
        raise SyntheticError(f"{name}: expected a finite number >= 0, got {value!r}")
    return v


def render_face(points, identity=None, image_size=(256, 256), rng=None, *, clutter=True, lighting=True,
                noise_sigma=3.0, blur_sigma=0.8, head=True, background=None):
    """Render a face-like BGR image from its 68 landmark positions.

    Every contour is a spline through its landmarks, painted with exact
    area coverage, so after the mild blur the landmarks lie on the 50 %
    level of smooth edges: the jaw (skin against hair / neck / background),
    the upper edge of the brows, the eye outline (sclera against lash line
    and lids), the nose base, the outer lip outline and the inner lip
    outline (dark mouth interior when open, a dark seam when closed).

    Parameters
    ----------
    points : (68, 2) array_like
        Landmarks in iBUG / 300-W order, ``(x, y)`` pixels.
    identity : Identity or dict, optional
        Colours, brow thickness, contrast (default: the mean face).
    image_size : (width, height)
    rng : int, numpy.random.Generator or None
        For the background, the lighting and the noise (independent streams,
        so switching one off leaves the others as they were).
    clutter : bool
        Random blurred shapes behind the face; False gives a flat colour.
    lighting : bool
        A linear gain gradient and a bias over the whole image.
    noise_sigma : float
        Standard deviation of the additive Gaussian noise, in grey levels.
    blur_sigma : float
        Gaussian blur of the painted image, in pixels (0: none).
    head : bool
        Paint hair, ears, a shadowed neck and shoulders around the face;
        False leaves only the face region (jaw and forehead) on the background.
    background : (H, W, 3) array, optional
        Paint over this image instead of generating a background.

    Returns
    -------
    (H, W, 3) uint8 ndarray

    Examples
    --------
    >>> pts = face_shape(sample_identity(0), pose=Pose(0.0, 130.0, 128.0, 128.0))
    >>> img = render_face(pts, sample_identity(0), (256, 256), rng=1, noise_sigma=0)
    >>> img.shape
    (256, 256, 3)
    """
    pts = as_points(points, 68, name="points")
    ident = _check_type(identity, Identity, "identity")
    w, h = _as_size(image_size)
    noise_sigma = _check_sigma(noise_sigma, "noise_sigma")
    blur_sigma = _check_sigma(blur_sigma, "blur_sigma")
    bg_rng, light_rng, noise_rng, extra_rng = _child_rngs(_as_rng(rng), 4)
    clothes = _muted(extra_rng, 30.0, 200.0, 60.0)
    if background is None:
        bg = _background(bg_rng, w, h, clutter)
    else:
        bg = np.asarray(background)
        if bg.shape != (h, w, 3):
            raise ImageError(f"background: expected shape {(h, w, 3)}, got {bg.shape}")
        bg = bg.astype(np.float32)
    light = _lighting(light_rng, w, h, lighting)
    return _render(pts, ident, bg, light, noise_sigma, noise_rng, blur_sigma, head, clothes)


def make_face(rng=None, image_size=(256, 256), identity=None, expression=None, pose=None, **render_options):
    """A random synthetic face image and its exact 68 landmarks.

    Parameters
    ----------
    rng : int, numpy.random.Generator or None
        Seed or generator (None: fresh entropy).  Identity, expression,
        pose and rendering use independent streams drawn from it, so fixing
        one of them (say ``identity=``) leaves the others unchanged.
    image_size : (width, height)
    identity, expression, pose : optional
        Use these instead of drawing them (:func:`sample_identity`,
        :func:`sample_expression`, :func:`sample_pose`).
    **render_options
        Passed to :func:`render_face`: ``clutter``, ``lighting``,
        ``noise_sigma``, ``blur_sigma``, ``head``, ``background``.

    Returns
    -------
    image : (H, W, 3) uint8 ndarray
        BGR.
    points : (68, 2) float64 ndarray

    Examples
    --------
    >>> image, points = make_face(7, image_size=(320, 240), noise_sigma=0)
    >>> image.shape, points.shape
    ((240, 320, 3), (68, 2))
    """
    rng = _as_rng(rng)
    size = _as_size(image_size)
    id_rng, ex_rng, pose_rng, render_rng = _child_rngs(rng, 4)
    ident = sample_identity(id_rng) if identity is None else _check_type(identity, Identity, "identity")
    expr = sample_expression(ex_rng) if expression is None else _check_type(expression, Expression, "expression")
    pose = sample_pose(pose_rng, size) if pose is None else _check_type(pose, Pose, "pose")
    points = face_shape(ident, expr, pose)
    image = render_face(points, ident, size, render_rng, **render_options)
    return image, points


def _check_count(n, name="n"):
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 0:
        raise SyntheticError(f"{name}: expected an integer >= 0, got {n!r}")
    return int(n)


def make_dataset(n, seed=0, image_size=(256, 256), **options):
    """`n` random faces: lists of images and of their ``(68, 2)`` landmarks.

    Face ``i`` is ``make_face(numpy.random.default_rng([seed, i]), ...)``,
    so it does not depend on `n`: a smaller set is a prefix of a larger one.

    Parameters
    ----------
    n : int
    seed : int
        Non-negative.  Different seeds give different people.
    image_size : (width, height)
    **options
        Passed to :func:`make_face` (e.g. ``noise_sigma=0``, ``clutter=False``,
        or a fixed ``expression=Expression()``).

    Returns
    -------
    images : list of (H, W, 3) uint8 ndarray
    shapes : list of (68, 2) float64 ndarray

    Examples
    --------
    >>> images, shapes = make_dataset(3, seed=0)
    >>> len(images), shapes[0].shape
    (3, (68, 2))
    """
    n = _check_count(n)
    seed = _check_count(seed, "seed")
    images, shapes = [], []
    for i in range(n):
        img, pts = make_face(np.random.default_rng([seed, i]), image_size, **options)
        images.append(img)
        shapes.append(pts)
    return images, shapes


def _write_image(path, image, image_format, jpeg_quality):
    if image_format == "png":
        ok, buf = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    else:
        ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
    if not ok:
        raise ImageError(f"{path}: OpenCV could not encode the image")
    buf.tofile(path)


def _write_pts_fallback(path, points):
    lines = "".join(f"{float(x) + 1.0!r} {float(y) + 1.0!r}\n" for x, y in np.asarray(points).tolist())
    with open(path, "w", encoding="ascii", newline="\n") as fh:
        fh.write(f"version: 1\nn_points: {len(points)}\n{{\n{lines}}}\n")


def write_dataset(out_dir, n, seed=0, prefix="face", image_format="jpg", progress=False,
                  jpeg_quality=95, image_size=(256, 256), **options):
    """Write `n` synthetic faces as ``<prefix>_0000.<ext>`` + ``<prefix>_0000.pts`` files.

    The ``.pts`` files are 1-based (300-W convention, see
    `aam.landmarks.write_pts`).  The committed ``data/synthetic`` sets were
    made with these defaults: ``write_dataset("data/synthetic/train", 60, seed=0)``
    and ``write_dataset("data/synthetic/test", 20, seed=1)``.

    Parameters
    ----------
    out_dir : str or path-like
        Created if missing.
    n : int
    seed : int
        Face ``i`` is the same as in ``make_dataset(n, seed)``.
    prefix : str
    image_format : {"jpg", "png"}
    progress : bool
        Print a counter to stderr.
    jpeg_quality : int
        0 - 100, for ``"jpg"``.
    image_size : (width, height)
    **options
        Passed to :func:`make_face`.

    Returns
    -------
    list of str
        The image paths; each ``.pts`` file has the same stem.

    Examples
    --------
    >>> paths = write_dataset(tmp_path / "faces", 2, seed=0)   # doctest: +SKIP
    >>> [os.path.basename(p) for p in paths]                    # doctest: +SKIP
    ['face_0000.jpg', 'face_0001.jpg']
    """
    n = _check_count(n)
    seed = _check_count(seed, "seed")
    fmt = str(image_format).lower().lstrip(".")
    fmt = {"jpeg": "jpg"}.get(fmt, fmt)
    if fmt not in ("jpg", "png"):
        raise SyntheticError(f"image_format: expected 'jpg' or 'png', got {image_format!r}")
    try:
        from ..landmarks import write_pts
    except ImportError:                         # keep working without the landmarks module
        write_pts = _write_pts_fallback
    out_dir = os.fspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    bar = progress_bar(total=n, desc="synth") if progress else None
    paths = []
    for i in range(n):
        image, points = make_face(np.random.default_rng([seed, i]), image_size, **options)
        stem = os.path.join(out_dir, f"{prefix}_{i:04d}")
        _write_image(f"{stem}.{fmt}", image, fmt, jpeg_quality)
        write_pts(f"{stem}.pts", points)
        paths.append(f"{stem}.{fmt}")
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return paths


# ---------------------------------------------------------------------------
# video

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

    def __len__(self):
        return len(self.face_present)


class _VideoFrames(Sequence):
    """Frames rendered on demand, identical to the eager ones."""

    def __init__(self, canvas, offsets, points, present, ident, light, noise_sigma, noise_seed,
                 blur_sigma, size, clothes):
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
        return _render(pts, self._ident, bg, self._light, self._noise_sigma, rng, self._blur, True,
                       self._clothes)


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


def make_video(n_frames=300, seed=0, image_size=(320, 240), jump_at=None, no_face=None, *, fps=25.0,
               face_size=0.42, clutter=True, lighting=True, noise_sigma=3.0, blur_sigma=0.8,
               background_motion=6.0, identity=None, lazy=False):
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

    Returns
    -------
    SyntheticVideo

    Examples
    --------
    >>> video = make_video(40, seed=0, jump_at=20, no_face=(30, 33))
    >>> len(video.frames), video.points.shape, int(video.face_present.sum())
    (40, (40, 68, 2), 37)
    """
    n = _check_count(n_frames, "n_frames")
    seed = _check_count(seed, "seed")
    w, h = _as_size(image_size)
    jumps = _events(jump_at, (n // 2,) if n > 1 else (), n, "jump_at", False)
    hidden = _events(no_face, ((n * 11 // 15, n * 11 // 15 + max(n // 30, 1)),) if n >= 4 else (),
                     n, "no_face", True)
    noise_sigma = _check_sigma(noise_sigma, "noise_sigma")
    blur_sigma = _check_sigma(blur_sigma, "blur_sigma")
    motion = _check_sigma(background_motion, "background_motion")
    master = np.random.default_rng(seed)
    id_rng, traj_rng, jump_rng, bg_rng, light_rng, noise_rng, extra_rng = _child_rngs(master, 7)
    ident = sample_identity(id_rng) if identity is None else _check_type(identity, Identity, "identity")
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
    hx, hy = _rotated_half_extent(max_angle)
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

    poses = [Pose(float(angle[i]), float(scale[i]), float(cx[i]), float(cy[i])) for i in range(n)]
    exprs = [Expression(float(mouth[i]), float(smile[i]), float(brows[i]), float(eyes[i])) for i in range(n)]
    present = np.ones(n, dtype=bool)
    for a, b in hidden:
        present[a:b] = False
    points = np.stack([face_shape(ident, e, p) for e, p in zip(exprs, poses)]) if n else np.zeros((0, 68, 2))
    points[~present] = np.nan

    # background: a larger clutter canvas panning slowly
    pad = int(math.ceil(motion)) + 1 if motion > 0 else 0
    canvas = _background(bg_rng, w + 2 * pad, h + 2 * pad, clutter)
    offsets = np.zeros((n, 2))
    if motion > 0:
        offsets[:, 0] = pad + _sinusoids(bg_rng, t, (400.0,), (motion,))
        offsets[:, 1] = pad + _sinusoids(bg_rng, t, (330.0,), (motion,))
    light = _lighting(light_rng, w, h, lighting)
    noise_seed = int(noise_rng.integers(0, 2 ** 63))
    frames = _VideoFrames(canvas, offsets, points, present, ident, light, noise_sigma, noise_seed,
                          blur_sigma, (w, h), _muted(extra_rng, 30.0, 200.0, 60.0))
    if not lazy:
        frames = [frames[i] for i in range(n)]
    return SyntheticVideo(frames=frames, points=points, face_present=present, identity=ident,
                          poses=poses, expressions=exprs, jump_at=jumps, no_face=hidden, fps=float(fps),
                          image_size=(w, h), seed=seed)


_CODECS = {".mp4": ("mp4v", "avc1"), ".m4v": ("mp4v",), ".mov": ("mp4v",),
           ".avi": ("MJPG", "XVID", "mp4v"), ".mkv": ("MJPG", "mp4v")}


def write_video(path, video, fps=None):
    """Write a :class:`SyntheticVideo` with OpenCV and its ground truth as ``<stem>_gt.npz``.

    The codec follows the extension: ``.mp4`` / ``.m4v`` / ``.mov`` use
    ``'mp4v'``, ``.avi`` and ``.mkv`` ``'MJPG'`` (both available in the
    OpenCV wheels); another codec is tried if the first does not open.
    The file is opened again with ``cv2.VideoCapture`` to check it.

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
    ImageError
        Unknown extension, no working codec, or the written file does not read back.

    Examples
    --------
    >>> write_video("talk.avi", make_video(50))      # doctest: +SKIP
    ('talk.avi', 'talk_gt.npz')
    """
    path = os.fspath(path)
    stem, ext = os.path.splitext(path)
    if ext.lower() not in _CODECS:
        raise ImageError(f"{path}: unsupported video extension {ext or '(none)'!r} "
                         f"(expected one of {', '.join(sorted(_CODECS))})")
    if not isinstance(video, SyntheticVideo):
        raise SyntheticError(f"video: expected a SyntheticVideo, got {type(video).__name__}")
    rate = float(video.fps if fps is None else fps)
    if not rate > 0:
        raise SyntheticError(f"fps: expected a positive number, got {fps!r}")
    w, h = video.image_size
    folder = os.path.dirname(path)
    if folder:
        os.makedirs(folder, exist_ok=True)
    writer = None
    for code in _CODECS[ext.lower()]:
        writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*code), rate, (w, h), True)
        if writer.isOpened():
            break
        writer.release()
        writer = None
    if writer is None:
        raise ImageError(f"{path}: OpenCV has no working codec for {ext} "
                         f"(tried {', '.join(_CODECS[ext.lower()])}); try .avi (MJPG)")
    try:
        for frame in video.frames:
            writer.write(np.ascontiguousarray(frame))
    finally:
        writer.release()
    cap = cv2.VideoCapture(path)
    ok = cap.isOpened() and cap.read()[0]
    cap.release()
    if not ok:
        raise ImageError(f"{path}: the video was written but OpenCV cannot read it back")
    gt_path = f"{stem}_gt.npz"
    np.savez_compressed(gt_path, points=np.asarray(video.points, dtype=np.float64),
                        face_present=np.asarray(video.face_present, dtype=bool),
                        fps=np.float64(rate), image_size=np.array([w, h], dtype=np.int64),
                        jump_at=np.array(video.jump_at, dtype=np.int64))
    return path, gt_path
