"""Input checks and conversions at the public boundary of the library.

Examples
--------
>>> as_points([[1, 2], [3, 4]]).dtype
dtype('float64')
>>> as_points([[1, 2, 3]], name="initial_shape")
Traceback (most recent call last):
aam.errors.ShapeError: initial_shape: expected an (N, 2) array of (x, y), got shape (1, 3)
>>> per_level_counts(15, 2, cap=10, name="n_shape")
[10, 10]
"""

from __future__ import annotations

import os

import cv2
import numpy as np
from numpy.typing import ArrayLike

from .errors import ImageError, ParameterError, ShapeError
from .features.resize import block_average
from .files import check_path, read_file
from .image_header import declared_size
from .limits import MAX_IMAGE_PIXELS

__all__ = ["as_points", "check_image", "as_gray", "as_gray_region", "read_image", "check_training_set",
           "per_level_counts", "as_count", "MAX_IMAGE_FILE_BYTES"]

#: Bytes of an image file `read_image` reads (2 GiB): an uncompressed 16-bit, four-channel
#: image of MAX_IMAGE_PIXELS pixels (aam/limits.py has no file-size limit for images).
MAX_IMAGE_FILE_BYTES = 8 * MAX_IMAGE_PIXELS


def as_points(points: ArrayLike, n_points: int | None = None, name: str = "points",
              spread: bool = False) -> np.ndarray:
    """Return `points` as a finite float64 ``(N, 2)`` array or raise `ShapeError`.

    Parameters
    ----------
    points : array_like
        Landmarks as ``(N, 2)`` ``(x, y)`` pairs.
    n_points : int, optional
        The required number of points.
    name : str
        Name of the argument, used in error messages.
    spread : bool
        Also require the points not to coincide (a shape a similarity can
        be fitted to).
    """
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name}: not a numeric array ({exc})") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ShapeError(f"{name}: expected an (N, 2) array of (x, y), got shape {arr.shape}")
    if n_points is not None and arr.shape[0] != n_points:
        raise ShapeError(f"{name}: expected {n_points} points, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.flatnonzero(~np.isfinite(arr).all(axis=1))[0])
        raise ShapeError(f"{name}: point {bad} is not finite ({arr[bad].tolist()})")
    if spread and (len(arr) == 0 or np.ptp(arr, axis=0).max() <= 1e-9):
        raise ShapeError(f"{name}: degenerate shape (all points coincide)")
    return arr


def check_image(image: np.ndarray, name: str = "image") -> tuple[int, int]:
    """Check that `image` is an image as OpenCV holds one; return its ``(H, W)``.

    Raises `ImageError` naming `name` for anything but a non-empty integer
    or float ``(H, W)`` / ``(H, W, C)`` numpy array. Pixel values are not
    read (see :func:`as_gray`).
    """
    if not isinstance(image, np.ndarray):
        raise ImageError(f"{name}: expected a numpy array, got {type(image).__name__}")
    if image.size == 0 or image.ndim not in (2, 3):
        raise ImageError(f"{name}: expected an (H, W) or (H, W, C) image, got shape {image.shape}")
    if image.dtype == np.bool_ or not (np.issubdtype(image.dtype, np.integer)
                                       or np.issubdtype(image.dtype, np.floating)):
        raise ImageError(f"{name}: unsupported dtype {image.dtype}")
    return image.shape[:2]


def as_gray(image: np.ndarray, name: str = "image") -> np.ndarray:
    """Return `image` as a float32 gray array in [0, 255] scale.

    Accepts what OpenCV returns: ``uint8``/``uint16``/float, ``(H, W)`` gray,
    ``(H, W, 3)`` BGR or ``(H, W, 4)`` BGRA. A caller that needs only part
    of a large image passes that slice (after :func:`check_image`), or uses
    :func:`as_gray_region`: only its pixels are converted and checked.
    """
    check_image(image, name)
    img = _gray_channel(image, name)
    if img.dtype == np.uint16:
        out = img.astype(np.float32) / 257.0
    else:
        out = img.astype(np.float32, copy=img.dtype != np.float32)
    _check_finite(image, out, name)
    return out


def as_gray_region(image: np.ndarray, box: tuple[int, int, int, int], block: int = 1,
                   name: str = "image") -> np.ndarray:
    """The part ``box = (x0, y0, x1, y1)`` of `image` as :func:`as_gray` gives it,
    averaged over `block` x `block` pixel blocks.

    The averaging (``cv2.INTER_AREA`` at ``1 / block``) is done in one pass
    from the image's own dtype, without a full-size float copy; it drops
    the last ``(y1 - y0) % block`` rows and ``(x1 - x0) % block`` columns.
    """
    check_image(image, name)
    x0, y0, x1, y1 = (int(v) for v in box)
    block = int(block)
    if block <= 1:
        return as_gray(image[y0:y1, x0:x1], name)
    height, width = (y1 - y0) // block, (x1 - x0) // block
    if height < 1 or width < 1:
        raise ImageError(f"{name}: region {box} is smaller than one {block} x {block} block")
    if image.ndim == 3 and image.shape[2] != 1:
        rows, x0 = _gray_channel(image[y0:y1, x0:x1], name), 0        # colour: only the crop to gray
    else:
        rows = _gray_channel(image, name)[y0:y1]
        if not rows.flags.c_contiguous:
            rows, x0 = np.ascontiguousarray(rows[:, x0:x1]), 0
    out = np.empty((height, width), np.float32)
    block_average(rows, x0, block, 1.0 / 257.0 if rows.dtype == np.uint16 else 1.0, out)
    _check_finite(image, out, name)
    return out


def _gray_channel(image, name):
    """`image` as one ``(H, W)`` gray channel in its own dtype (BGR and BGRA converted as OpenCV does)."""
    if image.ndim == 2:
        return image
    if image.shape[2] == 1:
        return image[:, :, 0]
    if image.shape[2] in (3, 4):
        img = image if image.dtype in (np.uint8, np.uint16, np.float32) else image.astype(np.float32)
        return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    raise ImageError(f"{name}: expected 1, 3 or 4 channels, got {image.shape[2]}")


def _check_finite(image, gray, name):
    """Raise `ImageError` when a float `image` gave a non-finite pixel in `gray`."""
    # min and max are NaN or infinite exactly when some pixel is, and need no image-sized mask
    if np.issubdtype(image.dtype, np.floating) and not (np.isfinite(gray.min()) and np.isfinite(gray.max())):
        raise ImageError(f"{name}: contains NaN or inf")


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image file as OpenCV does (``cv2.IMREAD_COLOR``: BGR uint8), raising `ImageError` naming the file.

    Only a regular file of at most ``MAX_IMAGE_FILE_BYTES`` is read, and an image whose header
    declares more than ``MAX_IMAGE_PIXELS`` pixels is refused before it is decoded
    (`aam.image_header.declared_size`); one whose header is not read there is refused after.

    Raises
    ------
    ImageError
        For a missing file, a folder, a FIFO or device, a file past ``MAX_IMAGE_FILE_BYTES``,
        an image past ``MAX_IMAGE_PIXELS``, or bytes OpenCV cannot decode.
    ParameterTypeError
        When `path` is not a file name.

    Examples
    --------
    >>> read_image("data/synthetic/train/face_0000.jpg").shape
    (256, 256, 3)
    >>> read_image("data/synthetic/train")
    Traceback (most recent call last):
    ...
    aam.errors.ImageError: data/synthetic/train: is a folder, not an image file
    """
    path = check_path(path)

    def error(message, line=None):
        return ImageError(f"{path}: {message}")

    data = read_file(path, max_bytes=MAX_IMAGE_FILE_BYTES, limit="MAX_IMAGE_FILE_BYTES", kind="an image file",
                     error=error, missing="no such image file")
    size = declared_size(data)
    if size is not None and size[0] * size[1] > MAX_IMAGE_PIXELS:
        raise error(f"declares {size[0]} x {size[1]} pixels, more than {MAX_IMAGE_PIXELS} (MAX_IMAGE_PIXELS)")
    try:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR) if data else None
    except cv2.error as exc:
        if "MAX_IMAGE_PIXELS" in str(exc):
            raise error("declares more pixels than OpenCV decodes (OPENCV_IO_MAX_IMAGE_PIXELS)") from None
        raise error(f"not a readable image (OpenCV: {getattr(exc, 'err', '') or 'cannot decode it'})") from None
    if image is None:
        raise error("not a readable image (corrupt or unsupported format)")
    if image.shape[0] * image.shape[1] > MAX_IMAGE_PIXELS:
        raise error(f"has {image.shape[1]} x {image.shape[0]} pixels, more than {MAX_IMAGE_PIXELS} (MAX_IMAGE_PIXELS)")
    return image


def check_training_set(images, shapes) -> tuple[list, list]:
    """Training images and their landmarks as lists, checked to pair up.

    Raises `ShapeError` unless there are at least 2 images, as many shapes
    as images, and every shape is a finite ``(N, 2)`` array with the same N.
    """
    images = list(images)
    shapes = [as_points(s, name=f"shapes[{i}]") for i, s in enumerate(shapes)]
    if len(images) != len(shapes):
        raise ShapeError(f"images and shapes differ in length ({len(images)} vs {len(shapes)})")
    if len(images) < 2:
        raise ShapeError(f"need at least 2 training images, got {len(images)}")
    n = len(shapes[0])
    for i, s in enumerate(shapes):
        if len(s) != n:
            raise ShapeError(f"shapes[{i}]: expected {n} points (as shapes[0]), got {len(s)}")
    return images, shapes


def per_level_counts(value, n_levels: int, cap: int | None = None, name: str = "n_shape",
                     default=None) -> list[int]:
    """A mode count per level, from an int (every level), one value per level, or None.

    Parameters
    ----------
    value : int, sequence of int or None
    n_levels : int
    cap : int, optional
        Counts above it are lowered to it (the modes a model has).
    name : str
        The argument, for error messages.
    default : sequence of int, optional
        The counts for None (else `cap` on every level).

    Raises
    ------
    ParameterError
        For a negative or non-integer count, or a sequence of the wrong length.
    """
    if value is None:
        counts = list(default) if default is not None else [cap] * n_levels
    else:
        values = [value] * n_levels if np.ndim(value) == 0 else list(np.ravel(value))
        if len(values) != n_levels:
            raise ParameterError(f"{name}: expected one value per level ({n_levels}), got {len(values)}")
        counts = [as_count(v, name) for v in values]
    return [min(v, cap) if cap is not None else v for v in counts]


def as_count(value, name: str, minimum: int = 0) -> int:
    """`value` as an int of at least `minimum`, or `ParameterError` naming `name`.

    Integers (Python's or numpy's) and floats with an integer value pass;
    booleans, strings, fractions and non-finite numbers do not.
    """
    ok = isinstance(value, (int, np.integer)) or (isinstance(value, (float, np.floating)) and np.isfinite(value)
                                                   and float(value).is_integer())
    if isinstance(value, (bool, np.bool_)) or not ok:
        raise ParameterError(f"{name}: expected an integer, got {value!r}")
    if int(value) < minimum:
        raise ParameterError(f"{name}: must be >= {minimum}, got {value!r}")
    return int(value)
