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
>>> as_count("3", "n_starts")
Traceback (most recent call last):
aam.errors.ParameterTypeError: n_starts: expected an integer, got '3'
>>> as_bool("no", "prior")
Traceback (most recent call last):
aam.errors.ParameterTypeError: prior: expected True or False, got 'no'
>>> as_fraction(1.5, "shape_variance")
Traceback (most recent call last):
aam.errors.ParameterError: shape_variance: expected a number in (0, 1], got 1.5
"""

from __future__ import annotations

import math
import os

import cv2
import numpy as np
from numpy.typing import ArrayLike

from .errors import FitError, ImageError, ParameterError, ParameterIndexError, ParameterTypeError, ShapeError
from .features.resize import block_average
from .files import check_path, read_file
from .image_header import declared_size
from .limits import MAX_IMAGE_PIXELS, MAX_POINTS
from .validation_loops import points_on_image

__all__ = ["as_points", "check_image", "as_gray", "as_gray_region", "gray_channel", "read_image", "check_training_set",
           "per_level_counts", "as_count", "as_bool", "as_number", "as_positive", "as_fraction", "as_choice",
           "as_index", "as_vector", "as_image_size", "as_list", "on_image", "check_on_image", "points_on_image",
           "MIN_ON_IMAGE", "MAX_IMAGE_FILE_BYTES"]

#: Bytes of an image file `read_image` reads (2 GiB): an uncompressed 16-bit, four-channel
#: image of MAX_IMAGE_PIXELS pixels (aam/limits.py has no file-size limit for images).
MAX_IMAGE_FILE_BYTES = 8 * MAX_IMAGE_PIXELS

#: The share of a fit's landmarks that must lie on the image: a start with fewer on it is refused
#: (:func:`check_on_image`), a fit that ends with fewer is reported as diverged (:func:`on_image`).
MIN_ON_IMAGE = 0.25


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
    img = gray_channel(image, name)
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
        rows, x0 = gray_channel(image[y0:y1, x0:x1], name), 0        # colour: only the crop to gray
    else:
        rows = gray_channel(image, name)[y0:y1]
        if not rows.flags.c_contiguous:
            rows, x0 = np.ascontiguousarray(rows[:, x0:x1]), 0
    out = np.empty((height, width), np.float32)
    block_average(rows, x0, block, 1.0 / 257.0 if rows.dtype == np.uint16 else 1.0, out)
    _check_finite(image, out, name)
    return out


def gray_channel(image: np.ndarray, name: str = "image") -> np.ndarray:
    """`image` as one ``(H, W)`` gray channel in its own dtype (BGR and BGRA converted as OpenCV does;
    other dtypes than uint8, uint16 and float32 to float32): what :func:`as_gray_region` reads, a
    quarter of :func:`as_gray`'s bytes for uint8. `image` has passed :func:`check_image`."""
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


def check_training_set(images, shapes, min_points: int = 2) -> tuple[list, list]:
    """Training images and their landmarks as lists, checked to pair up.

    Raises `ShapeError` unless there are at least 2 images, as many shapes
    as images, and every shape is a finite ``(N, 2)`` array with the same N,
    of at least `min_points` and at most :data:`~aam.limits.MAX_POINTS` points.
    """
    try:
        images, shapes = list(images), list(shapes)
    except TypeError:
        raise ParameterTypeError(f"images, shapes: expected sequences, got {type(images).__name__} and "
                                 f"{type(shapes).__name__}") from None
    shapes = [as_points(s, name=f"shapes[{i}]") for i, s in enumerate(shapes)]
    if len(images) != len(shapes):
        raise ShapeError(f"images and shapes differ in length ({len(images)} vs {len(shapes)})")
    if len(images) < 2:
        raise ShapeError(f"need at least 2 training images, got {len(images)}")
    n = len(shapes[0])
    if not min_points <= n <= MAX_POINTS:
        raise ShapeError(f"shapes[0]: expected {min_points} to {MAX_POINTS} points (aam.limits.MAX_POINTS), got {n}")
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
    ParameterTypeError
        For a count that is no integer, or a value that is neither one nor a flat sequence of them.
    ParameterError
        For a negative or fractional count, or a sequence of the wrong length.
    """
    if value is None:
        counts = list(default) if default is not None else [cap] * n_levels
    else:
        values = as_list(value, name, scalar=True)
        if np.ndim(value) == 0:
            values = values * n_levels
        if len(values) != n_levels:
            raise ParameterError(f"{name}: expected one value per level ({n_levels}), got {len(values)}")
        counts = [as_count(v, name) for v in values]
    return [min(v, cap) if cap is not None else v for v in counts]


def as_list(value, name: str, scalar: bool = False) -> list:
    """`value` as a list of its items: a flat sequence (list, tuple, 1-D array), not a string; with
    `scalar`, a single item too (as a list of one).

    Raises
    ------
    ParameterTypeError
        Naming `name`, for anything else (a nesting, a string, a mapping).
    """
    try:
        ndim = np.ndim(value)
    except ValueError:                      # a ragged nesting
        ndim = -1
    if isinstance(value, (str, bytes, dict)) or ndim not in ((0, 1) if scalar else (1,)):
        raise ParameterTypeError(f"{name}: expected {'one value or ' if scalar else ''}a flat sequence, "
                                 f"got {value!r:.80}")
    return [value] if ndim == 0 else list(value)


def _is_number(value) -> bool:
    """Whether `value` is a real number (Python's or numpy's), booleans excluded."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _limit_text(limit):
    return f" ({limit})" if limit else ""


def as_count(value, name: str, minimum: int = 0, maximum: int | None = None, limit: str | None = None) -> int:
    """`value` as an int in ``[minimum, maximum]``, or an error naming `name`.

    Integers (Python's or numpy's) and floats with an integer value pass.
    `limit` names where `maximum` comes from (``"aam.limits.MAX_STARTS"``),
    for the message.

    Raises
    ------
    ParameterTypeError
        For booleans, strings, None and anything else that is not a number.
    ParameterError
        For a fraction, a non-finite number or a value out of range.
    """
    if type(value) is not int:
        if not _is_number(value):
            raise ParameterTypeError(f"{name}: expected an integer, got {value!r}")
        if not float(value).is_integer():          # NaN and the infinities are not either
            raise ParameterError(f"{name}: expected an integer, got {value!r}")
    if value < minimum:
        raise ParameterError(f"{name}: must be >= {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ParameterError(f"{name}: must be at most {maximum}{_limit_text(limit)}, got {value!r}")
    return int(value)


def as_bool(value, name: str) -> bool:
    """`value` as a bool: Python's and numpy's booleans only (``"no"`` is not False), else
    `ParameterTypeError` naming `name`."""
    if value is True or value is False:
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    raise ParameterTypeError(f"{name}: expected True or False, got {value!r}")


def as_number(value, name: str, minimum: float | None = None, maximum: float | None = None, *,
              open_minimum: bool = False, open_maximum: bool = False, limit: str | None = None,
              infinite: bool = False) -> float:
    """`value` as a finite float within ``[minimum, maximum]`` (open ends when asked; an infinity too
    with `infinite`), or an error naming `name`.

    Raises
    ------
    ParameterTypeError
        For anything but a real number (booleans and strings included).
    ParameterError
        For NaN, an infinity or a value out of range.
    """
    if type(value) is not float and not _is_number(value):
        raise ParameterTypeError(f"{name}: expected a number, got {value!r}")
    v = float(value)
    low_bad = minimum is not None and (v <= minimum if open_minimum else v < minimum)
    high_bad = maximum is not None and (v >= maximum if open_maximum else v > maximum)
    if not (math.isfinite(v) or (infinite and not math.isnan(v))) or low_bad or high_bad:
        lo = "" if minimum is None else f"{'(' if open_minimum else '['}{minimum:g}"
        hi = "" if maximum is None else f"{maximum:g}{')' if open_maximum else ']'}"
        where = f"a number in {lo or '(-inf'}, {hi or 'inf)'}"
        raise ParameterError(f"{name}: expected {where}{_limit_text(limit) if high_bad else ''}, got {value!r}")
    return v


def as_positive(value, name: str, maximum: float | None = None, limit: str | None = None) -> float:
    """`value` as a finite float > 0 (and <= `maximum`): :func:`as_number`."""
    return as_number(value, name, 0.0, maximum, open_minimum=True, limit=limit)


def as_fraction(value, name: str) -> float:
    """`value` as a fraction in (0, 1] (a share of the variance, a scale): :func:`as_number`."""
    return as_number(value, name, 0.0, 1.0, open_minimum=True)


def as_choice(value, choices, name: str) -> str:
    """`value` if it is one of the strings `choices`; `ParameterTypeError` for a non-string,
    `ParameterError` for another string."""
    if not isinstance(value, str):
        raise ParameterTypeError(f"{name}: expected one of {', '.join(map(repr, choices))}, got {value!r}")
    if value not in choices:
        raise ParameterError(f"{name}: unknown {value!r}; choose one of {', '.join(map(repr, choices))}")
    return value


def as_index(value, n: int, name: str) -> int:
    """`value` as an index into `n` items, from the end when negative (``-n .. n-1``), in ``[0, n)``.

    Raises
    ------
    ParameterTypeError
        For anything but an integer (as :func:`as_count`).
    ParameterIndexError
        For an index out of range.
    """
    i = as_count(value, name, minimum=-(2 ** 62))
    if not -n <= i < n:
        raise ParameterIndexError(f"{name}: index {i} out of range for {n} item(s)")
    return i % n


def as_vector(value, name: str, max_length: int | None = None, length: int | None = None,
              flat: bool = False) -> np.ndarray:
    """`value` as a finite 1-D float64 array (of `length`, or at most `max_length`), or an error naming `name`;
    with `flat`, any array is flattened first.

    Raises
    ------
    ParameterTypeError
        When `value` is not numeric.
    ParameterError
        For another number of dimensions or values, or a NaN or an infinity.
    """
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterTypeError(f"{name}: expected a sequence of numbers, got {value!r}") from None
    if flat:
        v = v.ravel()
    if v.ndim != 1:
        raise ParameterError(f"{name}: expected a 1-D sequence of numbers, got shape {v.shape}")
    if length is not None and len(v) != length:
        raise ParameterError(f"{name}: expected {length} values, got {len(v)}")
    if max_length is not None and len(v) > max_length:
        raise ParameterError(f"{name}: at most {max_length} values, got {len(v)}")
    if not np.all(np.isfinite(v)):
        raise ParameterError(f"{name}: contains NaN or inf ({v.tolist()})")
    return v


def as_samples(value, name: str = "coordinates", min_rows: int = 2) -> np.ndarray:
    """`value` as a finite ``(M, K)`` float64 array of at least `min_rows` rows (samples), or a ShapeError
    naming `name`.

    >>> as_samples([[1, 2], [3, 4]]).shape
    (2, 2)
    """
    try:
        x = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ShapeError(f"{name}: not a numeric array") from None
    if x.ndim != 2 or len(x) < min_rows or not np.all(np.isfinite(x)):
        raise ShapeError(f"{name}: expected a finite (M, K) array of M >= {min_rows} rows, got shape {x.shape}")
    return x


def as_image_size(value, name: str = "image_size") -> tuple[int, int]:
    """`value` as an image size ``(width, height)`` of positive integers, at most
    :data:`~aam.limits.MAX_IMAGE_PIXELS` pixels in all.

    Raises
    ------
    ParameterTypeError
        For anything but a pair of integers.
    ParameterError
        For a size below 1 x 1 or past the limit.
    """
    values = as_list(value, name)
    if len(values) != 2:
        raise ParameterTypeError(f"{name}: expected (width, height), got {value!r}")
    width, height = (as_count(v, name, minimum=1) for v in values)
    if width * height > MAX_IMAGE_PIXELS:
        raise ParameterError(f"{name}: {width} x {height} is more than {MAX_IMAGE_PIXELS} pixels "
                             f"(aam.limits.MAX_IMAGE_PIXELS)")
    return width, height


def on_image(points: np.ndarray, image_shape: tuple) -> bool:
    """Whether at least :data:`MIN_ON_IMAGE` of `points` (finite float64 ``(N, 2)``) lie on an image
    of `image_shape` ``(H, W, ...)``."""
    return points_on_image(points, image_shape[1], image_shape[0]) >= MIN_ON_IMAGE * len(points)


def check_on_image(points: np.ndarray, image_shape: tuple, box=None) -> None:
    """Refuse a fit's start `points` of which less than :data:`MIN_ON_IMAGE` lies on the image
    (:func:`on_image`); `box` is the box it was placed in, if any (for the message).

    Raises
    ------
    ImageError
        For an image smaller than 2 x 2 pixels (the fits read 2 x 2 neighbourhoods).
    FitError
        Naming the box (or ``initial_shape``) and the image size: too little of the face to fit is on it.
    """
    if image_shape[0] < 2 or image_shape[1] < 2:
        raise ImageError(f"image: {image_shape[1]} x {image_shape[0]} pixels is too small to fit a model to")
    if not on_image(points, image_shape):
        height, width = image_shape[:2]
        inside = points_on_image(points, width, height)
        name = "initial_shape" if box is None else f"box {np.asarray(box, dtype=np.float64).tolist()}"
        raise FitError(f"{name}: the start lies outside the {width} x {height} image ({inside} of {len(points)} "
                       f"landmarks on it, at least {MIN_ON_IMAGE:.0%} needed)")
