"""Still faces: one random face (:func:`make_face`), many (:func:`make_dataset`), and on disk (:func:`write_dataset`).

Face ``i`` of a set is ``make_face(numpy.random.default_rng([seed, i]))``,
so it does not depend on the size of the set.

Examples
--------
>>> from aam.synthetic import make_dataset
>>> images, shapes = make_dataset(2, seed=0, noise_sigma=0)
>>> images[0].shape, shapes[0].shape
((256, 256, 3), (68, 2))
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import cv2
import numpy as np

from ..errors import ImageError, SyntheticError
from ..landmarks import write_pts
from ..progress import progress as progress_bar
from .arguments import as_count, as_parameters, as_rng, as_size, child_rngs
from .faces import Expression, Identity, Pose, face_shape, sample_expression, sample_identity, sample_pose
from .render import render_face

__all__ = ["make_face", "make_dataset", "write_dataset"]


def make_face(rng: int | np.random.Generator | None = None, *, image_size: Sequence[int] = (256, 256),
              identity: Identity | dict | None = None, expression: Expression | dict | None = None,
              pose: Pose | dict | None = None, **render_options) -> tuple[np.ndarray, np.ndarray]:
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
    rng = as_rng(rng)
    size = as_size(image_size)
    id_rng, ex_rng, pose_rng, render_rng = child_rngs(rng, 4)
    ident = sample_identity(id_rng) if identity is None else as_parameters(identity, Identity, "identity")
    expr = sample_expression(ex_rng) if expression is None else as_parameters(expression, Expression, "expression")
    pose = sample_pose(pose_rng, size) if pose is None else as_parameters(pose, Pose, "pose")
    points = face_shape(ident, expr, pose)
    image = render_face(points, ident, size, render_rng, **render_options)
    return image, points


def make_dataset(n: int, *, seed: int = 0, image_size: Sequence[int] = (256, 256),
                 **options) -> tuple[list[np.ndarray], list[np.ndarray]]:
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
    n = as_count(n)
    seed = as_count(seed, "seed")
    images, shapes = [], []
    for i in range(n):
        img, pts = make_face(np.random.default_rng([seed, i]), image_size=image_size, **options)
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


def write_dataset(out_dir: str | os.PathLike, n: int, *, seed: int = 0, prefix: str = "face",
                  image_format: str = "jpg", progress: bool = False, jpeg_quality: int = 95,
                  image_size: Sequence[int] = (256, 256), **options) -> list[str]:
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
        Face ``i`` is the same as in ``make_dataset(n, seed=seed)``.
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
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     paths = write_dataset(folder, 2, seed=0, image_size=(64, 64))
    ...     sorted(os.listdir(folder))
    ['face_0000.jpg', 'face_0000.pts', 'face_0001.jpg', 'face_0001.pts']
    """
    n = as_count(n)
    seed = as_count(seed, "seed")
    fmt = str(image_format).lower().lstrip(".")
    fmt = {"jpeg": "jpg"}.get(fmt, fmt)
    if fmt not in ("jpg", "png"):
        raise SyntheticError(f"image_format: expected 'jpg' or 'png', got {image_format!r}")
    out_dir = os.fspath(out_dir)
    os.makedirs(out_dir, exist_ok=True)
    bar = progress_bar(total=n, desc="synth", enabled=progress)
    paths = []
    for i in range(n):
        image, points = make_face(np.random.default_rng([seed, i]), image_size=image_size, **options)
        stem = os.path.join(out_dir, f"{prefix}_{i:04d}")
        _write_image(f"{stem}.{fmt}", image, fmt, jpeg_quality)
        write_pts(f"{stem}.pts", points)
        paths.append(f"{stem}.{fmt}")
        bar.update(1)
    bar.close()
    return paths
