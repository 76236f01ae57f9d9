"""The face: its parameters (identity, expression, pose), random draws of them, and its 68 landmarks.

:func:`face_shape` is pure geometry: an :class:`Identity` (the person),
an :class:`Expression` and a :class:`Pose` (a similarity into the image)
give a ``(68, 2)`` array in the iBUG / 300-W markup order
(:data:`IBUG_68_GROUPS`).  The contours are built in a canonical frame one
face width wide (the distance between jaw points 0 and 16) and centred near
the origin; the pose scales, rotates and moves it.  ``sample_*`` draw
random parameters from a seed.

Examples
--------
>>> from aam.synthetic.faces import IBUG_68_GROUPS, face_shape, sample_expression, sample_identity
>>> points = face_shape(sample_identity(0), sample_expression(0))
>>> points[IBUG_68_GROUPS["left_eye"]].shape
(6, 2)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from .arguments import as_parameters, as_rng, as_size

__all__ = [
    "IBUG_68_GROUPS",
    "Identity",
    "Expression",
    "Pose",
    "sample_identity",
    "sample_expression",
    "sample_pose",
    "face_half_extent",
    "face_shape",
    "turn_points",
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
    """A similarity placing the canonical face in the image, after an optional head turn.

    ``p_image = scale * R(angle) @ turn(p_canonical, yaw) + (tx, ty)``, where
    the canonical face is 1 unit wide and centred near the origin.

    Attributes
    ----------
    angle : float
        Degrees, counter-clockwise as seen on screen (OpenCV's convention,
        as ``cv2.getRotationMatrix2D``).
    scale : float
        Face width in pixels.
    tx, ty : float
        Image position of the canonical origin (roughly the face centre).
    yaw : float
        Head turn about the vertical axis, degrees (positive: the face turns
        towards the image's right); see :func:`turn_points`.
    """

    angle: float = 0.0
    scale: float = 1.0
    tx: float = 0.0
    ty: float = 0.0
    yaw: float = 0.0


def sample_identity(rng: int | np.random.Generator | None = None) -> Identity:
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
    rng = as_rng(rng)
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


def sample_expression(rng: int | np.random.Generator | None = None) -> Expression:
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
    rng = as_rng(rng)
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


def face_half_extent(angle: float) -> tuple[float, float]:
    """Half width and half height, in face widths, of a box around the canonical origin that
    holds the landmarks of any sampled face rotated by `angle` degrees."""
    c, s = abs(math.cos(math.radians(angle))), abs(math.sin(math.radians(angle)))
    return c * _HALF_W + s * _HALF_H, s * _HALF_W + c * _HALF_H


def sample_pose(rng: int | np.random.Generator | None = None, image_size: Sequence[int] = (256, 256), *,
                face_size: tuple[float, float] = (0.43, 0.58), max_angle: float = 15.0,
                margin: float = 0.03) -> Pose:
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
    rng = as_rng(rng)
    w, h = as_size(image_size)
    lo, hi = face_size
    side = min(w, h)
    scale = rng.uniform(lo, hi) * side
    angle = rng.uniform(-max_angle, max_angle)
    hx, hy = face_half_extent(angle)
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


#: Depth of the nose points (27-35) in front of the head's cylinder, in face widths: bridge to tip, then base.
_NOSE_DEPTH = np.array([0.04, 0.08, 0.12, 0.16, 0.10, 0.12, 0.14, 0.12, 0.10])


def turn_points(canonical: np.ndarray, yaw: float) -> np.ndarray:
    """Canonical landmarks of a head turned by `yaw` degrees, seen from the front (orthographic).

    The head is a vertical cylinder one face width across (depth
    ``sqrt(0.25 - x**2)``) with the nose in front of it; each point is
    rotated about the vertical axis and projected: ``x' = x cos(yaw) + z
    sin(yaw)``. The far side of the face narrows and its jaw outline moves
    in, as in a real head turn (a 2-D picture, not a 3-D render).

    Examples
    --------
    >>> p = face_shape()
    >>> q = turn_points(p, 30.0)
    >>> bool(q[16, 0] - q[8, 0] < p[16, 0] - p[8, 0]), bool(q[30, 0] > p[30, 0])
    (True, True)
    """
    pts = np.array(canonical, dtype=np.float64)
    if yaw == 0.0:
        return pts
    z = 0.9 * np.sqrt(np.clip(0.25 - pts[:, 0] ** 2, 0.0, None))
    if len(pts) == 68:
        z[27:36] += _NOSE_DEPTH
    th = math.radians(yaw)
    pts[:, 0] = pts[:, 0] * math.cos(th) + z * math.sin(th)
    return pts


def face_shape(identity: Identity | dict | None = None, expression: Expression | dict | None = None,
               pose: Pose | dict | None = None) -> np.ndarray:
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
    ident = as_parameters(identity, Identity, "identity")
    expr = as_parameters(expression, Expression, "expression")
    pose = as_parameters(pose, Pose, "pose")
    pts = turn_points(_canonical(ident, expr), pose.yaw)
    th = math.radians(pose.angle)
    c, s = pose.scale * math.cos(th), pose.scale * math.sin(th)
    out = np.stack([c * pts[:, 0] + s * pts[:, 1] + pose.tx,
                    -s * pts[:, 0] + c * pts[:, 1] + pose.ty], axis=1)
    return np.round(out * _QUANTUM) / _QUANTUM
