"""Rendering: a face painted from its 68 landmarks onto a scene.

:func:`render_face` paints every contour (jaw, brows, eye lids, nose base,
lips) as a smooth interpolating spline through its landmarks, filled with
exact area coverage (:mod:`aam.synthetic.raster`) and lightly blurred, so
each landmark lies on the 50 % level of a smooth edge.  The scene around it
-- a cluttered background, a linear lighting gradient and additive Gaussian
noise -- comes from independent random streams, each of which can be
switched off.

Examples
--------
>>> from aam.synthetic import face_shape, render_face
>>> points = face_shape(pose=dict(scale=120.0, tx=128.0, ty=128.0))
>>> image = render_face(points, rng=0, clutter=False, lighting=False, noise_sigma=0)
>>> image.shape, image.dtype
((256, 256, 3), dtype('uint8'))
>>> len(np.unique(image[:20, :20].reshape(-1, 3), axis=0))     # one flat colour where the face is not
1
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from statistics import NormalDist

import cv2
import numpy as np
from numpy.typing import ArrayLike

from ..errors import ImageError
from ..validation import as_points
from .arguments import as_nonnegative, as_parameters, as_rng, as_size, child_rngs
from .faces import Identity
from .raster import Canvas, coverage, ellipse, normals, ribbon, spline

__all__ = ["render_face", "render_scene", "make_background", "make_lighting", "muted_colour"]


# ---------------------------------------------------------------------------
# the face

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
        ears = [ellipse(c + side * 0.49 * s * u + 0.1 * s * v, 0.06 * s, 0.12 * s, u, n=32) for side in (-1, 1)]
        paint(ears, skin * 0.82, exact=False)

    # skin: jaw spline through points 0-16, closed by an elliptical forehead arc,
    # shaded darker towards the outline
    t = np.linspace(0.0, np.pi, 41)[1:-1]
    forehead = c + np.cos(t)[:, None] * (0.5 * s) * u - np.sin(t)[:, None] * fb * v
    skin_poly = np.concatenate([spline(pts[0:17], n=6), forehead])
    box, m = canvas.mask([skin_poly])
    if box is not None:
        dist = cv2.distanceTransform((m > 0.5).astype(np.uint8), cv2.DIST_L2, 5)
        shade = 1.0 - 0.2 * np.exp(dist * np.float32(-1.0 / (0.07 * s)))
        x0, y0, w, h = box
        roi = canvas.img[y0:y0 + h, x0:x0 + w]
        roi += m[:, :, None] * (shade[:, :, None] * skin - roi)
    cheeks = [ellipse(c + side * 0.27 * s * u + 0.32 * s * v, 0.09 * s, 0.07 * s, u, n=24) for side in (-1, 1)]
    paint(cheeks, skin * np.array([0.92, 0.88, 1.05], dtype=np.float32), alpha=0.5, soft=0.05 * s, exact=False)

    # brows: a band below the landmark curve (their upper edge), thinner at the tail
    brow_color = skin + 0.9 * k * (np.array(ident.hair, dtype=np.float32) * 0.75 - skin)
    th = ident.brow_thickness * s
    bands = []
    for idx in ([21, 20, 19, 18, 17], [22, 23, 24, 25, 26]):      # inner to outer
        curve = spline(pts[idx], n=6)
        tt = np.linspace(0.0, 1.0, len(curve))
        width = th * (1.0 - 0.55 * tt ** 1.5)
        width[0] *= 0.7
        width[-1] *= 0.5
        n = normals(curve)
        down = 1.0 if float(np.mean(n @ v)) > 0 else -1.0
        bands.append(np.concatenate([curve, (curve + down * width[:, None] * n)[::-1]]))
    paint(bands, brow_color, soft=0.004 * s)

    # eyes: socket shadow, lid crease, sclera, iris and pupil (clipped by the lids),
    # glint, lash line just outside the upper lid, a faint line below the lower lid
    eyes = [pts[36:42], pts[42:48]]
    ews = [float(np.hypot(*(e[3] - e[0]))) for e in eyes]
    centres = [e.mean(axis=0) for e in eyes]
    uppers = [spline(e[[0, 1, 2, 3]], n=8) for e in eyes]
    lowers = [spline(e[[3, 4, 5, 0]], n=8) for e in eyes]
    paint([ellipse(cc - 0.08 * ew * v, 0.72 * ew, 0.5 * ew, u, n=32) for cc, ew in zip(centres, ews)],
          skin * 0.78, alpha=0.4 * k, soft=0.12 * max(ews), exact=False)
    paint([ribbon(up, -0.16 * ew, 0.3 * ew) for up, ew in zip(uppers, ews)], skin * 0.72,
          alpha=0.45 * k, soft=0.035 * max(ews), exact=False)
    outlines = [np.concatenate([up[:-1], lo[:-1]]) for up, lo in zip(uppers, lowers)]
    box, eye_mask = paint(outlines, (214.0, 222.0, 230.0))
    if box is not None:
        rs = [0.25 * ew for ew in ews]
        iris_m = coverage([ellipse(cc, r, r, u, n=48) for cc, r in zip(centres, rs)], box)
        canvas.blend(box, iris_m * eye_mask, ident.iris)
        pupil_m = coverage([ellipse(cc, 0.42 * r, 0.42 * r, u, n=32) for cc, r in zip(centres, rs)], box)
        canvas.blend(box, pupil_m * eye_mask, (18.0, 16.0, 20.0))
        glint_m = coverage([ellipse(cc + 0.4 * r * (u - v), 0.13 * r, 0.13 * r, u, n=16)
                             for cc, r in zip(centres, rs)], box)
        canvas.blend(box, glint_m * eye_mask, (235.0, 238.0, 240.0), alpha=0.7)
    dark = np.array([24.0, 20.0, 26.0], dtype=np.float32)
    lashes = []
    for up, ew in zip(uppers, ews):
        tt = np.linspace(0.0, 1.0, len(up))
        lashes.append(ribbon(up, 0.0, 0.05 * ew * (0.35 + 0.65 * np.sin(np.pi * tt) ** 0.6)))
    paint(lashes, dark + 0.35 * (1.0 - k) * (skin - dark))
    lids = []
    for lo, ew in zip(lowers, ews):
        tt = np.linspace(0.0, 1.0, len(lo))
        lids.append(ribbon(lo, 0.0, 0.025 * ew * (0.3 + 0.7 * np.sin(np.pi * tt))))
    paint(lids, skin * 0.55, alpha=0.6 * k, exact=False)

    # nose: bridge side shading, alar wings, shadow under the base, the base line
    # through points 31-35, nostrils, a highlight on the tip
    nw = float(np.hypot(*(pts[35] - pts[31])))
    sides, wings = [], []
    for side, base in ((-1.0, pts[31]), (1.0, pts[35])):
        start = pts[27] + side * 0.065 * s * u
        end = pts[30] + side * 0.34 * nw * u - 0.03 * s * v
        line = start + np.linspace(0.0, 1.0, 8)[:, None] * (end - start)
        sides.append(ribbon(line, 0.013 * s, 0.013 * s))
        wing = spline(np.array([base, base + side * 0.018 * s * u - 0.045 * s * v,
                                base - side * 0.035 * s * u - 0.085 * s * v]), n=8)
        wings.append(ribbon(wing, 0.006 * s, 0.006 * s))
    paint(sides, skin * 0.82, alpha=0.6 * k, soft=0.015 * s, exact=False)
    nose_dark = skin * (1.0 - 0.5 * k)
    paint(wings, nose_dark, alpha=0.7, soft=0.006 * s, exact=False)
    base = spline(pts[31:36], n=8)
    paint([ribbon(base, 0.05 * s, -0.004 * s)], skin * 0.8, alpha=0.5 * k, soft=0.015 * s, exact=False)
    paint([ribbon(base, 0.009 * s, 0.006 * s)], nose_dark, soft=0.004 * s)
    nostrils = [ellipse(0.45 * pts[a] + 0.55 * pts[b] - 0.02 * s * v, 0.032 * s, 0.014 * s, u, n=24)
                for a, b in ((31, 32), (35, 34))]
    paint(nostrils, skin * 0.3, alpha=0.85 * k, soft=0.004 * s, exact=False)
    paint([ellipse(pts[30] - 0.015 * s * v, 0.035 * s, 0.03 * s, u, n=24)],
          np.minimum(skin * 1.15, 255.0), alpha=0.5, soft=0.02 * s, exact=False)

    # mouth: the whole outer outline as upper lip, the lower lip over it, the dark
    # interior between the inner lip lines, and the seam along the upper inner line
    lips = skin + k * (np.array(ident.lips, dtype=np.float32) - skin)
    outer_up = spline(pts[48:55], n=6)
    outer_low = spline(pts[[54, 55, 56, 57, 58, 59, 48]], n=6)
    inner_up = spline(pts[60:65], n=6)
    inner_low = spline(pts[[64, 65, 66, 67, 60]], n=6)
    paint([np.concatenate([outer_up, outer_low[1:-1]])], lips * 0.9, soft=0.003 * s)
    paint([np.concatenate([outer_low, inner_low[::-1]])], lips, soft=0.003 * s)
    paint([np.concatenate([inner_up[:-1], inner_low[:-1]])], (36.0, 26.0, 50.0))
    paint([ribbon(inner_up, 0.004 * s, 0.004 * s)], lips * 0.42, soft=0.003 * s)


# ---------------------------------------------------------------------------
# the scene

def muted_colour(rng: np.random.Generator, *, lo: float = 30.0, hi: float = 225.0,
                 chroma: float = 55.0) -> np.ndarray:
    """A random BGR colour: a grey level plus a moderate tint."""
    return np.clip(rng.uniform(lo, hi) + rng.uniform(-chroma, chroma, 3), 0.0, 255.0)


def make_background(rng: np.random.Generator, width: int, height: int, *, clutter: bool = True) -> np.ndarray:
    """A float32 BGR background: blurred random shapes over a smooth colour field, or a flat colour."""
    base = muted_colour(rng, lo=50.0, hi=200.0, chroma=30.0)
    if not clutter:
        return np.broadcast_to(base.astype(np.float32), (height, width, 3)).copy()
    field = rng.uniform(-45.0, 45.0, (3, 3, 3)) + base
    img = cv2.resize(np.clip(field, 0, 255).astype(np.float32), (width, height),
                     interpolation=cv2.INTER_CUBIC)
    img = np.clip(img, 0, 255).astype(np.uint8)
    side = min(width, height)
    for _ in range(int(rng.integers(18, 34))):
        kind = int(rng.integers(0, 4))
        color = tuple(float(v) for v in muted_colour(rng))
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


def make_lighting(rng: np.random.Generator, width: int, height: int, *,
                  enabled: bool = True) -> tuple[np.ndarray, np.float32] | None:
    """A linear gain field (H, W) and a bias, or None when not `enabled`; always draws the
    same numbers from `rng`, so switching it off leaves later draws as they were."""
    phi, strength, bias = rng.uniform(0.0, 2.0 * math.pi), rng.uniform(0.15, 0.45), rng.uniform(-18.0, 18.0)
    if not enabled:
        return None
    x = (np.arange(width, dtype=np.float32) - 0.5 * (width - 1)) * np.float32(math.cos(phi))
    y = (np.arange(height, dtype=np.float32) - 0.5 * (height - 1)) * np.float32(math.sin(phi))
    gain = 1.0 + np.float32(strength / max(width, height)) * (y[:, None] + x[None, :])
    return gain.astype(np.float32), np.float32(bias)


@functools.lru_cache(maxsize=1)
def _normal_quantiles():
    """The quantiles of 65536 equal-probability bins of the standard normal (made on first use)."""
    inv = NormalDist().inv_cdf
    return np.array([inv((i + 0.5) / 65536.0) for i in range(65536)], dtype=np.float32)


def _gaussian_noise(rng, shape):
    """Standard normal float32 noise, fast: the quantiles of 65536 equal-probability bins,
    picked by random 16-bit integers (tails cut at about 4.3 sigma)."""
    return _normal_quantiles()[rng.integers(0, 65536, size=shape, dtype=np.uint16)]


def _finish(img, light, noise_sigma, noise_rng, blur_sigma):
    if blur_sigma > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma)
    if light is not None:
        gain, bias = light
        img = img * gain[:, :, None] + bias
    if noise_sigma > 0:
        img = img + _gaussian_noise(noise_rng, img.shape) * np.float32(noise_sigma)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def render_scene(points: np.ndarray | None, ident: Identity, background: np.ndarray,
                 light: tuple[np.ndarray, np.float32] | None, noise_sigma: float, noise_rng: np.random.Generator,
                 blur_sigma: float, head: bool, clothes: ArrayLike, occluders=None) -> np.ndarray:
    """Paint the face of `points` (None: no face) over a copy of `background`, then blur, light, add noise.

    The arguments are checked already (see :func:`render_face`): `background`
    a float32 ``(H, W, 3)`` image (:func:`make_background`), `light` from
    :func:`make_lighting`, `clothes` the BGR colour of the shirt; `occluders`
    ``[(polygon, BGR colour), ...]`` painted in front of the face.  Returns
    the ``(H, W, 3)`` uint8 image.
    """
    canvas = Canvas(background.copy())
    if points is not None:
        _paint_face(canvas, points, ident, head=head, clothes=clothes)
    for polygon, colour in occluders or ():
        canvas.paint([polygon], colour, soft=1.0)
    return _finish(canvas.img, light, noise_sigma, noise_rng, blur_sigma)


def render_face(points: ArrayLike, identity: Identity | dict | None = None, image_size: Sequence[int] = (256, 256),
                rng: int | np.random.Generator | None = None, *, clutter: bool = True, lighting: bool = True,
                noise_sigma: float = 3.0, blur_sigma: float = 0.8, head: bool = True,
                background: np.ndarray | None = None) -> np.ndarray:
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
    >>> from aam.synthetic import Pose, face_shape, sample_identity
    >>> pts = face_shape(sample_identity(0), pose=Pose(0.0, 130.0, 128.0, 128.0))
    >>> img = render_face(pts, sample_identity(0), (256, 256), rng=1, noise_sigma=0)
    >>> img.shape
    (256, 256, 3)
    """
    pts = as_points(points, 68, name="points")
    ident = as_parameters(identity, Identity, "identity")
    w, h = as_size(image_size)
    noise_sigma = as_nonnegative(noise_sigma, "noise_sigma")
    blur_sigma = as_nonnegative(blur_sigma, "blur_sigma")
    bg_rng, light_rng, noise_rng, extra_rng = child_rngs(as_rng(rng), 4)
    clothes = muted_colour(extra_rng, lo=30.0, hi=200.0, chroma=60.0)
    if background is None:
        bg = make_background(bg_rng, w, h, clutter=clutter)
    else:
        bg = np.asarray(background)
        if bg.shape != (h, w, 3):
            raise ImageError(f"background: expected shape {(h, w, 3)}, got {bg.shape}")
        bg = bg.astype(np.float32)
    light = make_lighting(light_rng, w, h, enabled=lighting)
    return render_scene(pts, ident, bg, light, noise_sigma, noise_rng, blur_sigma, head, clothes)
