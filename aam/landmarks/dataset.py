"""Dataset folders: every image paired with the landmark file of the same name.

`load_dataset` reads a folder into a `Dataset` and reports every problem of
the folder at once, in one `DatasetError`; `read_landmarks` reads one
landmark file of any known format, chosen by its extension.
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ..errors import (DatasetError, ImageError, LandmarkFileError, ParameterError, ParameterIndexError,
                      ParameterTypeError)
from ..files import check_path
from ..validation import read_image
from .asf import read_asf, read_asf_file
from .contours import default_contours
from .ljson import read_ljson
from .pts import read_pts

__all__ = ["IMAGE_EXTENSIONS", "LANDMARK_EXTENSIONS", "Dataset", "load_dataset", "read_landmarks", "evenly_spread"]

#: Image file extensions `load_dataset` looks for (compared lower-case).
IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff")

#: Landmark file extensions, in the order `load_dataset` prefers them.
LANDMARK_EXTENSIONS = (".pts", ".asf", ".ljson", ".json")


def read_landmarks(path: str | os.PathLike, *, image_size: Sequence[float] | None = None) -> np.ndarray:
    """Read a landmark file of any known format, chosen by its extension.

    Parameters
    ----------
    path : str or path-like
        A ``.pts``, ``.asf``, ``.ljson`` or ``.json`` file (case-insensitive).
    image_size : (width, height), optional
        For ``.asf`` files only (see `read_asf`); ignored otherwise.

    Returns
    -------
    points : (N, 2) float64 ndarray
        ``(x, y)`` 0-based pixel coordinates.

    Raises
    ------
    LandmarkFileError
        For an unknown extension or a bad file.

    Examples
    --------
    >>> read_landmarks("data/synthetic/train/face_0000.pts").shape
    (68, 2)
    """
    path = check_path(path)
    ext = os.path.splitext(os.fsdecode(path))[1].lower()
    if ext == ".pts":
        return read_pts(path)
    if ext == ".asf":
        return read_asf(path, image_size)
    if ext in (".ljson", ".json"):
        return read_ljson(path)
    raise LandmarkFileError(
        path, f"unknown landmark file extension {ext or '(none)'!r} (expected .pts, .asf, .ljson or .json)")


class Dataset(Sequence):
    """Images paired with their landmarks, as `load_dataset` finds them.

    A sequence of ``(image, points)`` samples sorted by name.

    Attributes
    ----------
    folder : str or None
    names : list of str
        The common file stem of each sample.
    image_paths, landmark_paths : list of str
    shapes : list of (N, 2) float64 ndarray
    contours : list of (indices, closed)
        From the .asf paths when the files are .asf, else `default_contours`.

    Examples
    --------
    >>> ds = load_dataset("data/synthetic/train", read_images=False)
    >>> ds
    Dataset('data/synthetic/train', 60 samples, 68 points)
    >>> image, points = ds[0]                 # the image is read now
    >>> image.shape, points.shape
    ((256, 256, 3), (68, 2))
    >>> ds.shapes_array().shape
    (60, 68, 2)
    """

    def __init__(self, names: Iterable[str], image_paths: Iterable[str], landmark_paths: Iterable[str],
                 shapes: Iterable[np.ndarray], contours: Iterable, *,
                 images: Iterable[np.ndarray] | None = None, folder: str | None = None) -> None:
        self.names = list(names)
        self.image_paths = list(image_paths)
        self.landmark_paths = list(landmark_paths)
        self.shapes = list(shapes)
        self.contours = list(contours)
        self.folder = folder
        self._images = None if images is None else list(images)
        m = len(self.names)
        if not (len(self.image_paths) == len(self.landmark_paths) == len(self.shapes) == m
                and (self._images is None or len(self._images) == m)):
            raise ParameterError("Dataset: names, paths, shapes (and images) must have one entry per sample")

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, index: int | slice) -> tuple[np.ndarray, np.ndarray] | Dataset:
        if isinstance(index, slice):
            return self.subset(range(len(self))[index])
        i = range(len(self))[index]          # IndexError and negative indices as lists have them
        return self.image(i), self.shapes[i]

    def __repr__(self) -> str:
        n = self.n_points
        return f"Dataset({self.folder!r}, {len(self)} samples, {n} points)"

    @property
    def n_points(self) -> int | None:
        """Number of landmarks per sample (None for an empty dataset)."""
        return int(self.shapes[0].shape[0]) if self.shapes else None

    @property
    def images(self) -> list[np.ndarray]:
        """All images, BGR uint8 as OpenCV loads them (read now and kept if not loaded yet)."""
        if self._images is None:
            self._images = [read_image(p) for p in self.image_paths]
        return self._images

    def image(self, i: int) -> np.ndarray:
        """Image `i`: the loaded one, or read from disk now (not kept)."""
        if self._images is not None:
            return self._images[i]
        return read_image(self.image_paths[i])

    def shapes_array(self) -> np.ndarray:
        """All shapes stacked as an ``(M, N, 2)`` float64 array."""
        return np.stack(self.shapes) if self.shapes else np.zeros((0, 0, 2))

    def _index(self, i):
        """Sample index `i` (negative counts from the end) or `ParameterIndexError`."""
        try:
            return range(len(self))[i]
        except IndexError:
            raise ParameterIndexError(f"subset: index {i} is out of range for {len(self)} samples") from None

    def subset(self, selection: Callable[[str], bool] | ArrayLike) -> Dataset:
        """A new `Dataset` with some of the samples.

        Parameters
        ----------
        selection : callable, sequence of int, or boolean mask
            A predicate called with each sample's name, indices (in the
            order wanted), or a boolean mask of length ``len(self)``.

        Raises
        ------
        ParameterIndexError
            For an index out of range or a mask of another length (an
            ``IndexError`` too).
        ParameterTypeError
            For a selection of another kind (a ``TypeError`` too).

        Examples
        --------
        >>> ds = load_dataset("data/synthetic/train", read_images=False)
        >>> len(ds.subset(lambda name: name < "face_0010"))
        10
        >>> ds.subset([3, 0]).names
        ['face_0003', 'face_0000']
        """
        if callable(selection):
            idx = [i for i, name in enumerate(self.names) if selection(name)]
        else:
            sel = np.asarray(selection)
            if sel.dtype == np.bool_:
                if sel.shape != (len(self),):
                    raise ParameterIndexError(f"subset: boolean mask of shape {sel.shape} for {len(self)} samples")
                idx = np.flatnonzero(sel).tolist()
            elif sel.size == 0:
                idx = []
            elif np.issubdtype(sel.dtype, np.integer) and sel.ndim == 1:
                idx = [self._index(int(i)) for i in sel]
            else:
                raise ParameterTypeError("subset: expected a predicate, indices or a boolean mask")
        pick = lambda seq: [seq[i] for i in idx]  # noqa: E731
        return Dataset(pick(self.names), pick(self.image_paths), pick(self.landmark_paths),
                       pick(self.shapes), self.contours,
                       images=None if self._images is None else pick(self._images), folder=self.folder)


class _Sample(NamedTuple):
    name: str
    image_path: str
    landmark_path: str
    points: np.ndarray
    image: np.ndarray | None          # kept only when the images are read
    contours: list | None             # the .asf paths, None for other formats


def load_dataset(folder: str | os.PathLike, *, read_images: bool = True) -> Dataset:
    """Pair every image of a folder with the landmark file of the same name.

    Images are ``.jpg .jpeg .png .bmp .tif .tiff`` (any case); the landmark
    file is the ``.pts`` of the same stem, else the ``.asf``, ``.ljson`` or
    ``.json``.  Hidden files (name starting with ``.``) are ignored, and so
    are ``.json`` files without an image (they may be metadata).

    Parameters
    ----------
    folder : str or path-like
    read_images : bool
        Read (and check) every image now; otherwise `Dataset.image` reads
        them when asked.  ``.asf`` files need their image's size, so their
        images are decoded either way.

    Returns
    -------
    Dataset

    Raises
    ------
    DatasetError
        Listing every problem at once, each naming its file: an image
        without landmarks, landmarks without an image, a bad landmark file
        (with its line), an unreadable image, point counts disagreeing with
        the majority; or a folder that is missing, cannot be read or holds no
        pairs.  A FIFO, a device or a broken link among the files is a bad
        file like any other (it is never read from).

    Examples
    --------
    >>> ds = load_dataset("data/synthetic/train", read_images=False)
    >>> len(ds), ds.n_points, ds.names[0], ds.landmark_paths[0]
    (60, 68, 'face_0000', 'data/synthetic/train/face_0000.pts')
    """
    folder = os.fsdecode(check_path(folder, "folder"))
    if not os.path.exists(folder):
        raise DatasetError(folder, ["the folder does not exist"])
    if not os.path.isdir(folder):
        raise DatasetError(folder, ["not a folder"])
    try:
        images, marks = _scan_folder(folder)
    except OSError as exc:
        raise DatasetError(folder, [f"cannot be read ({exc.strerror or exc})"]) from None
    problems = _pairing_problems(folder, images, marks)
    samples, read_problems = _read_samples(images, marks, read_images)
    problems += read_problems
    if samples:
        contours, agreement_problems = _agreement(samples)
        problems += agreement_problems
    if problems:
        raise DatasetError(folder, problems)
    if not samples:
        raise DatasetError(folder, [
            "no image with a landmark file of the same name (images: "
            + " ".join(IMAGE_EXTENSIONS) + "; landmarks: " + " ".join(LANDMARK_EXTENSIONS) + ")"])
    names, image_paths, mark_paths, shapes, imgs, _ = (list(col) for col in zip(*samples))
    return Dataset(names, image_paths, mark_paths, shapes, contours,
                   images=imgs if read_images else None, folder=folder)


def _scan_folder(folder):
    """``{stem: [image paths]}`` and ``{stem: {landmark extension: path}}`` of `folder`.

    Every entry but a folder counts: a FIFO, a device or a broken link named like an image or
    a landmark file is paired like a file, so that reading it reports what it is.
    """
    images, marks = {}, {}
    with os.scandir(folder) as it:
        for entry in sorted(it, key=lambda e: e.name):
            if entry.name.startswith(".") or _is_folder(entry):
                continue
            stem, ext = os.path.splitext(entry.name)
            ext = ext.lower()
            if ext in IMAGE_EXTENSIONS:
                images.setdefault(stem, []).append(entry.path)
            elif ext in LANDMARK_EXTENSIONS:
                marks.setdefault(stem, {}).setdefault(ext, entry.path)
    return images, marks


def _is_folder(entry):
    """Whether a scandir entry is a folder (or a link to one); False for one that cannot be
    followed (a symlink loop), which its reader reports."""
    try:
        return entry.is_dir()
    except OSError:
        return False


def _pairing_problems(folder, images, marks):
    """Images without landmarks, landmarks without an image, several images of one name."""
    problems = []
    for stem in sorted(set(images) | set(marks)):
        if stem not in marks:
            problems.extend(f"{p}: no landmark file (.pts, .asf, .ljson or .json) of the same name"
                            for p in images[stem])
        elif stem not in images and set(marks[stem]) != {".json"}:
            problems.extend(f"{p}: no image of the same name" for e, p in marks[stem].items() if e != ".json")
        elif stem in images and len(images[stem]) > 1:
            problems.append(f"{os.path.join(folder, stem)}.*: several images share this name: "
                            + ", ".join(os.path.basename(p) for p in images[stem]))
    return problems


def _read_samples(images, marks, read_images):
    """The readable pairs as `_Sample` s, and the problems of the others, by name."""
    samples, problems = [], []
    for stem in sorted(set(images) & set(marks)):
        if len(images[stem]) > 1:
            continue
        image_path = images[stem][0]
        ext = next(e for e in LANDMARK_EXTENSIONS if e in marks[stem])
        mark_path = marks[stem][ext]
        image = None
        image_failed = False
        if read_images or ext == ".asf":
            try:
                image = read_image(image_path)
            except ImageError as exc:
                problems.append(str(exc))
                image_failed = True
        try:
            if ext == ".asf":
                asf = read_asf_file(mark_path)
                points = None if image_failed else asf.points((image.shape[1], image.shape[0]))
                contours = asf.contours
            else:
                points = read_landmarks(mark_path)
                contours = None
        except LandmarkFileError as exc:
            problems.append(str(exc))
            continue
        if not image_failed:
            samples.append(_Sample(stem, image_path, mark_path, points,
                                   image if read_images else None, contours))
    return samples, problems


def _majority(values):
    """The most common value (ties: the first met) and its count."""
    return Counter(values).most_common(1)[0]


def _agreement(samples):
    """The contours of the dataset, and the samples disagreeing with the majority.

    Point counts must agree; so must the paths of the .asf files (of the
    majority's point count).  Without .asf files, `default_contours`.
    """
    problems = []
    counts = [len(s.points) for s in samples]
    n_points, agree = _majority(counts)
    for s, c in zip(samples, counts):
        if c != n_points:
            problems.append(f"{s.landmark_path}: {c} points, but {agree} of {len(samples)} "
                            f"landmark files have {n_points}")
    asf_samples = [s for s in samples if s.contours is not None and len(s.points) == n_points]
    if not asf_samples:
        return default_contours(n_points), problems
    contours, agree = _majority([tuple(s.contours) for s in asf_samples])
    contours = list(contours)
    for s in asf_samples:
        if s.contours != contours:
            problems.append(f"{s.landmark_path}: its paths (contours) differ from those of {agree} of "
                            f"{len(asf_samples)} .asf files")
    return contours, problems


def evenly_spread(n: int, count: int) -> np.ndarray:
    """The indices of at most `count` of `n` samples, evenly spread from the first to the last (for
    :meth:`Dataset.subset`): the images a step that needs only some of a set's reads.

    >>> evenly_spread(10, 4).tolist()
    [0, 3, 6, 9]
    """
    return np.unique(np.linspace(0, n - 1, min(count, n)).round().astype(int))
