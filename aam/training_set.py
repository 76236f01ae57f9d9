"""Training sets: every landmark held, the images read again on each pass that needs them.

A model's training makes several passes over its images (textures, then the
start regression's views). Held in memory, 10^5 images would not fit;
:func:`as_training_set` takes them as two sequences (as before), a folder, a
:class:`~aam.landmarks.Dataset`, or a sequence or re-iterable of ``(image,
points)`` pairs, and :meth:`TrainingSet.images` reads them one at a time.

Examples
--------
>>> data = as_training_set("data/synthetic/train")       # a folder: images read when a pass needs them
>>> len(data), data.shapes[0].shape
(60, (68, 2))
>>> image = next(iter(data.images()))
>>> image.shape
(256, 256, 3)
>>> as_training_set(iter([]))
Traceback (most recent call last):
aam.errors.ParameterTypeError: images: an iterator, which can be read only once; training reads its images \
several times: pass a sequence, a folder, an aam.Dataset or a re-iterable of (image, points)
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Sequence

import numpy as np

from .errors import AAMError, ParameterTypeError, ShapeError
from .landmarks import Dataset, load_dataset
from .validation import check_training_set

__all__ = ["TrainingSet", "as_training_set", "map_in_order"]


class TrainingSet:
    """Landmarks of M images, held, and one pass over the images on each call of :meth:`images`.

    Attributes
    ----------
    shapes : list of (N, 2) float64 ndarray
    contours : list or None
        The dataset's contours, when the images came from a folder or a Dataset.
    """

    def __init__(self, shapes: list, passes, contours=None):
        self.shapes, self._passes, self.contours = shapes, passes, contours

    def __len__(self) -> int:
        return len(self.shapes)

    def images(self) -> Iterator[np.ndarray]:
        """The images, in order, each read (or made) as the pass reaches it.

        Raises
        ------
        ShapeError
            When a re-iterable gives other pairs than on its first pass.
        """
        n = 0
        for n, (image, points) in enumerate(self._passes(), 1):
            if n > len(self.shapes) or (points is not None and not np.array_equal(
                    np.asarray(points, dtype=np.float64), self.shapes[n - 1])):
                raise ShapeError(f"images: the pairs changed between two passes over them (pair {n - 1})")
            yield image
        if n != len(self.shapes):
            raise ShapeError(f"images: a pass over the pairs gave {n}, the first {len(self.shapes)}")


def as_training_set(images, shapes=None, *, min_points: int = 2) -> TrainingSet:
    """The training set of `images` and `shapes`, checked (:func:`~aam.validation.check_training_set`).

    Parameters
    ----------
    images : sequence of ndarray, str, path-like, Dataset, or iterable of (image, points)
        Images (with `shapes`); without `shapes`, a folder (read as :func:`~aam.load_dataset`
        reads it, the images when needed), a :class:`~aam.landmarks.Dataset`, or a sequence or
        re-iterable (an object whose ``iter()`` starts again) of ``(image, points)`` pairs.
    shapes : sequence of (N, 2) array_like, optional
    min_points : int

    Raises
    ------
    ParameterTypeError
        For a one-shot iterator (training reads the images several times), or pairs that are not pairs.
    ShapeError, DatasetError
        As :func:`~aam.validation.check_training_set` and :func:`~aam.load_dataset`.
    """
    if shapes is not None:
        images, shapes = check_training_set(images, shapes, min_points)
        return TrainingSet(shapes, lambda: zip(images, [None] * len(images)))
    if isinstance(images, (str, os.PathLike)):
        images = load_dataset(images, read_images=False)
    if isinstance(images, Dataset):
        dataset = images
        _, shapes = check_training_set(range(len(dataset)), dataset.shapes, min_points)
        return TrainingSet(shapes, lambda: ((dataset.image(i), None) for i in range(len(dataset))),
                           dataset.contours)
    if not isinstance(images, Iterable) or isinstance(images, np.ndarray):
        raise ParameterTypeError(f"images: expected images and shapes, a folder, an aam.Dataset or (image, points) "
                                 f"pairs, got {type(images).__name__}")
    if iter(images) is images:
        raise ParameterTypeError("images: an iterator, which can be read only once; training reads its images "
                                 "several times: pass a sequence, a folder, an aam.Dataset or a re-iterable of "
                                 "(image, points)")
    pairs = images
    points = [_pair(pair, i)[1] for i, pair in enumerate(pairs)]
    _, shapes = check_training_set(range(len(points)), points, min_points)
    if isinstance(pairs, Sequence):
        return TrainingSet(shapes, lambda: (_pair(pair, i)[0:1] + (None,) for i, pair in enumerate(pairs)))
    return TrainingSet(shapes, lambda: (_pair(pair, i) for i, pair in enumerate(pairs)))


def _pair(pair, i):
    """``(image, points)`` of pair `i`, checked to be a pair."""
    if not isinstance(pair, Sequence) or isinstance(pair, (str, bytes)) or len(pair) != 2:
        what = type(pair).__name__ + (f" of length {len(pair)}" if isinstance(pair, Sequence) else "")
        raise ParameterTypeError(f"images[{i}]: expected an (image, points) pair, got {what}")
    return tuple(pair)


def map_in_order(task, items, context, jobs: int = 1, client=None):
    """``(item, task(context, item))`` of each item, in order: a training's per-image work. Here, its errors
    raised as they are, when `jobs` is 1; else on :func:`aam.batch.map_model`'s pool or `client`, an item's
    error then raised naming its image (``images[i]``), and the items read as the work goes.

    >>> [value for _, value in map_in_order(lambda context, item: context * item, [1, 2], 10)]
    [10, 20]
    """
    if jobs == 1 and client is None:
        yield from ((item, task(context, item)) for item in items)
        return
    from .batch import map_model            # aam.batch loads models: imported here, not with the models
    pending, next_index = {}, 0
    for outcome in map_model(task, items, context, jobs=jobs, client=client):
        if not outcome.ok:
            raise AAMError(f"images[{outcome.index}]: {outcome.error}")
        pending[outcome.index] = (outcome.item, outcome.value)
        while next_index in pending:
            yield pending.pop(next_index)
            next_index += 1
