"""Landmark files and dataset folders.

Readers and writers for the three landmark formats met in face alignment,
and a loader that pairs every image of a folder with its landmark file.
Every reader returns a float64 ``(N, 2)`` array of ``(x, y)`` 0-based pixel
coordinates (pixel centres on integers, as OpenCV has them).

============  ==========================================================
format        what it is
============  ==========================================================
``.pts``      IBUG / 300-W / Cootes: ``version: 1``, ``n_points: N``,
              ``{``, N lines ``x y``, ``}``; 1-based in the file.
``.asf``      IMM / AAM-API: relative coordinates, one row per point with
              its path id, type and connectivity, then the host image.
``.ljson``    menpo's JSON landmarks (versions 1, 2 and 3): points stored
              as ``(y, x)``, 0-based.
============  ==========================================================

Contours -- the lines drawn through the points, which the models use for
display and profile normals -- are a list of ``(indices, closed)`` tuples:
``indices`` a tuple of point indices in order along the contour, ``closed``
a bool.

Every parse error is a `LandmarkFileError` naming the file and, where it
has one, the 1-based line.  `load_dataset` collects all problems of a folder
into one `DatasetError`.
"""

import os
from collections import Counter
from collections.abc import Sequence

import numpy as np

from ..errors import DatasetError, ImageError, LandmarkFileError
from ..validation import read_image
from .asf import AsfFile, read_asf, read_asf_file, write_asf
from .contours import IBUG68_CONTOURS, contours_to_edges, default_contours, validate_contours
from .ljson import read_ljson, write_ljson
from .pts import read_pts, write_pts

__all__ = [
    "IBUG68_CONTOURS",
    "IMAGE_EXTENSIONS",
    "LANDMARK_EXTENSIONS",
    "AsfFile",
    "Dataset",
    "contours_to_edges",
    "default_contours",
    "load_dataset",
    "read_asf",
    "read_asf_file",
    "read_landmarks",
    "read_ljson",
    "read_pts",
    "validate_contours",
    "write_asf",
    "write_ljson",
    "write_pts",
]

#: Image file extensions `load_dataset` looks for (compared lower-case).
IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff")

#: Landmark file extensions, in the order `load_dataset` prefers them.
LANDMARK_EXTENSIONS = (".pts", ".asf", ".ljson", ".json")


# ---------------------------------------------------------------------------
# any format

def read_landmarks(path, image_size=None):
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
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext == ".pts":
        return read_pts(path)
    if ext == ".asf":
        return read_asf(path, image_size)
    if ext in (".ljson", ".json"):
        return read_ljson(path)
    raise LandmarkFileError(
        path, f"unknown landmark file extension {ext or '(none)'!r} (expected .pts, .asf, .ljson or .json)")


# ---------------------------------------------------------------------------
# datasets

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
    >>> ds = load_dataset("imm_face_db")                         # doctest: +SKIP
    >>> train = ds.subset(lambda name: int(name[:2]) <= 30)       # doctest: +SKIP
    >>> image, points = train[0]                                  # doctest: +SKIP
    """

    def __init__(self, names, image_paths, landmark_paths, shapes, contours,
                 images=None, folder=None):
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
            raise ValueError("Dataset: names, paths, shapes (and images) must have one entry per sample")

    def __len__(self):
        return len(self.names)

    def __getitem__(self, index):
        if isinstance(index, slice):
            return self.subset(range(len(self))[index])
        i = range(len(self))[index]          # IndexError and negative indices as lists have them
        return self.image(i), self.shapes[i]

    def __repr__(self):
        n = self.n_points
        return f"Dataset({self.folder!r}, {len(self)} samples, {n} points)"

    @property
    def n_points(self):
        """Number of landmarks per sample (None for an empty dataset)."""
        return int(self.shapes[0].shape[0]) if self.shapes else None

    @property
    def images(self):
        """All images, BGR uint8 as OpenCV loads them (read now and kept if not loaded yet)."""
        if self._images is None:
            self._images = [read_image(p) for p in self.image_paths]
        return self._images

    def image(self, i):
        """Image `i`: the loaded one, or read from disk now (not kept)."""
        if self._images is not None:
            return self._images[i]
        return read_image(self.image_paths[i])

    def shapes_array(self):
        """All shapes stacked as an ``(M, N, 2)`` float64 array."""
        return np.stack(self.shapes) if self.shapes else np.zeros((0, 0, 2))

    def subset(self, selection):
        """A new `Dataset` with some of the samples.

        Parameters
        ----------
        selection : callable, sequence of int, or boolean mask
            A predicate called with each sample's name, indices (in the
            order wanted), or a boolean mask of length ``len(self)``.

        Examples
        --------
        >>> test = ds.subset(lambda name: int(name.split("-")[0]) > 30)  # doctest: +SKIP
        """
        if callable(selection):
            idx = [i for i, name in enumerate(self.names) if selection(name)]
        else:
            sel = np.asarray(selection)
            if sel.dtype == np.bool_:
                if sel.shape != (len(self),):
                    raise IndexError(f"subset: boolean mask of shape {sel.shape} for {len(self)} samples")
                idx = np.flatnonzero(sel).tolist()
            elif sel.size == 0:
                idx = []
            elif np.issubdtype(sel.dtype, np.integer) and sel.ndim == 1:
                idx = [range(len(self))[int(i)] for i in sel]
            else:
                raise TypeError("subset: expected a predicate, indices or a boolean mask")
        pick = lambda seq: [seq[i] for i in idx]  # noqa: E731
        return Dataset(pick(self.names), pick(self.image_paths), pick(self.landmark_paths),
                       pick(self.shapes), self.contours,
                       None if self._images is None else pick(self._images), self.folder)


def _majority(values):
    """The most common value (ties: the first met) and its count."""
    return Counter(values).most_common(1)[0]


def load_dataset(folder, read_images=True):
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
        the majority; or a folder that is missing or holds no pairs.

    Examples
    --------
    >>> ds = load_dataset("lfpw/testset", read_images=False)  # doctest: +SKIP
    >>> len(ds), ds.n_points                                  # doctest: +SKIP
    (224, 68)
    """
    folder = os.fspath(folder)
    if not os.path.exists(folder):
        raise DatasetError(folder, ["the folder does not exist"])
    if not os.path.isdir(folder):
        raise DatasetError(folder, ["not a folder"])

    images, marks = {}, {}
    with os.scandir(folder) as it:
        for entry in sorted(it, key=lambda e: e.name):
            if entry.name.startswith(".") or not entry.is_file():
                continue
            stem, ext = os.path.splitext(entry.name)
            ext = ext.lower()
            if ext in IMAGE_EXTENSIONS:
                images.setdefault(stem, []).append(entry.path)
            elif ext in LANDMARK_EXTENSIONS:
                marks.setdefault(stem, {}).setdefault(ext, entry.path)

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

    samples = []   # (stem, image path, landmark path, points, image or None, asf contours or None)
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
            samples.append((stem, image_path, mark_path, points, image if read_images else None, contours))

    if samples:
        counts = [len(s[3]) for s in samples]
        n_points, agree = _majority(counts)
        for s, c in zip(samples, counts):
            if c != n_points:
                problems.append(f"{s[2]}: {c} points, but {agree} of {len(samples)} "
                                f"landmark files have {n_points}")
        asf_samples = [s for s in samples if s[5] is not None and len(s[3]) == n_points]
        if asf_samples:
            contours, agree = _majority([tuple(s[5]) for s in asf_samples])
            contours = list(contours)
            for s in asf_samples:
                if s[5] != contours:
                    problems.append(f"{s[2]}: its paths (contours) differ from those of {agree} of "
                                    f"{len(asf_samples)} .asf files")
        else:
            contours = default_contours(n_points)
    if problems:
        raise DatasetError(folder, problems)
    if not samples:
        raise DatasetError(folder, [
            "no image with a landmark file of the same name (images: "
            + " ".join(IMAGE_EXTENSIONS) + "; landmarks: " + " ".join(LANDMARK_EXTENSIONS) + ")"])
    names, image_paths, mark_paths, shapes, imgs, _ = (list(col) for col in zip(*samples))
    return Dataset(names, image_paths, mark_paths, shapes, contours,
                   imgs if read_images else None, folder)
