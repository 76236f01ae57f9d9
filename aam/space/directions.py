"""Edits along a mode or a learnt attribute direction, and direction files.

A :class:`Direction` is a change of a face's coordinates: of the shape coordinates ``c``
(``space="shape"``), of the texture coordinates ``b`` (``"texture"``) or of both (``"joint"``,
``c`` then ``b``), all in sigma units. ``k`` steps of it are added to a face and the rest is held.

:func:`mode_direction` is one sigma along one mode. :func:`learn_direction` learns the change that
best explains a label (Blanz & Vetter 1999): for a number per face, the least-squares regression of
the coordinates on the label, ``sum (y_i - y_mean)(x_i - x_mean) / sum (y_i - y_mean)^2``: the change
per unit of the label; for two classes, the same with the classes as 0 and 1, which is the
difference of the class means: one step goes from a typical face of one class to one of the other.

Directions are saved as small JSON files (:meth:`Direction.save`) and checked when read
(:func:`load_direction`).

Examples
--------
>>> rng = np.random.default_rng(0)
>>> coords = rng.normal(size=(200, 4))
>>> age = 3.0 * coords[:, 1] + rng.normal(0, 0.1, 200)          # the label follows coordinate 1
>>> d = learn_direction(coords, age, space="shape", name="age")
>>> bool(np.abs(d.vector - [0, 1 / 3, 0, 0]).max() < 0.05)         # 1/3 of a sigma per year
True
>>> parse_mode_edit("2=-1.5")
(1, -1.5)
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ModelFileError, ParameterError, ParameterIndexError, ShapeError
from ..files import check_path
from ..jsonfile import read_json_file
from ..landmarks.text import write_text_atomic
from ..validation import as_choice, as_count, as_number, as_samples, as_vector

__all__ = ["Direction", "SPACES", "mode_direction", "learn_direction", "load_direction", "parse_mode_edit", "parse_step",
           "DIRECTION_FORMAT"]

#: What a direction moves.
SPACES = ("shape", "texture", "joint")
#: The ``format`` and ``version`` a direction file carries.
DIRECTION_FORMAT = ("aam-direction", 1)
_MAX_VALUES = 100_000


@dataclass
class Direction:
    """A change of a face's coordinates (sigma units) per step.

    Attributes
    ----------
    vector : (K,) ndarray
        The change: shape coordinates, texture coordinates, or shape then texture ones.
    space : {"shape", "texture", "joint"}
    n_shape, n_texture : int
        The model's numbers of shape and texture modes the direction was made for.
    name : str
    """

    vector: np.ndarray
    space: str
    n_shape: int
    n_texture: int = 0
    name: str = ""

    def __post_init__(self):
        self.space = as_choice(self.space, SPACES, "space")
        self.n_shape = as_count(self.n_shape, "n_shape", maximum=_MAX_VALUES)
        self.n_texture = as_count(self.n_texture, "n_texture", maximum=_MAX_VALUES)
        if not isinstance(self.name, str) or len(self.name) > 200:
            raise ParameterError(f"name: expected a short string, got {self.name!r:.80}")
        expected = {"shape": self.n_shape, "texture": self.n_texture, "joint": self.n_shape + self.n_texture}
        self.vector = as_vector(self.vector, "vector", length=expected[self.space])

    def apply(self, c: ArrayLike, b: ArrayLike = (), k: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """``(c, b)`` moved by `k` steps (the coordinates the direction does not touch are held).

        Raises
        ------
        ShapeError
            For coordinates of another model than the direction's.
        """
        c, b = as_vector(c, "c"), as_vector(b, "b")
        k = as_number(k, "k")
        if (self.space != "texture" and len(c) != self.n_shape) or (self.space != "shape" and len(b) != self.n_texture):
            raise ShapeError(f"{self.name or 'direction'}: made for {self.n_shape} shape and {self.n_texture} "
                             f"texture coordinates; the face has {len(c)} and {len(b)}")
        step = k * self.vector
        if self.space == "shape":
            return c + step, b.copy()
        if self.space == "texture":
            return c.copy(), b + step
        return c + step[: self.n_shape], b + step[self.n_shape:]

    def save(self, path: str | os.PathLike) -> None:
        """Write the direction as a JSON file (atomically)."""
        path = check_path(path)
        payload = {"format": DIRECTION_FORMAT[0], "version": DIRECTION_FORMAT[1], "name": self.name,
                   "space": self.space, "n_shape": self.n_shape, "n_texture": self.n_texture,
                   "vector": [float(v) for v in self.vector]}
        write_text_atomic(path, json.dumps(payload, indent=1) + "\n")


def load_direction(path: str | os.PathLike) -> Direction:
    """The direction saved in the JSON file `path`, checked.

    Raises
    ------
    ModelFileError
        Naming `path`: not a direction file, another version, missing or ill-typed entries,
        a vector of the wrong length or with non-finite values.
    """
    path = check_path(path)

    def error(message, line=None):
        return ModelFileError(f"{path}{f', line {line}' if line else ''}: {message}")

    data = read_json_file(path, kind="a direction file", error=error)
    if not isinstance(data, dict) or data.get("format") != DIRECTION_FORMAT[0]:
        raise error(f"not an aam direction file (no \"format\": \"{DIRECTION_FORMAT[0]}\")")
    if data.get("version") != DIRECTION_FORMAT[1]:
        raise error(f"direction file version {data.get('version')!r}; this aam reads version {DIRECTION_FORMAT[1]}")
    missing = [key for key in ("space", "n_shape", "vector") if key not in data]
    if missing:
        raise error(f"missing {', '.join(missing)}")
    vector = data["vector"]
    if not isinstance(vector, list) or len(vector) > _MAX_VALUES or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in vector):
        raise error(f"vector: expected a list of at most {_MAX_VALUES} numbers")
    try:
        return Direction(np.array(vector, dtype=np.float64), data["space"], data["n_shape"],
                         data.get("n_texture", 0), data.get("name", ""))
    except (ParameterError, ShapeError) as exc:
        raise error(str(exc)) from None


def mode_direction(model, mode: int, *, space: str = "shape") -> Direction:
    """One sigma along shape mode (or texture mode, ``space="texture"``) `mode` (0-based) of `model`.

    Raises
    ------
    ParameterIndexError
        For a mode the model does not have.
    """
    space = as_choice(space, ("shape", "texture"), "space")
    n_shape, n_texture = _mode_counts(model)
    n = n_shape if space == "shape" else n_texture
    mode = as_count(mode, "mode")
    if mode >= n:
        raise ParameterIndexError(f"mode: {space} mode {mode + 1} asked (1-based); the model has {n}")
    vector = np.zeros(n)
    vector[mode] = 1.0
    return Direction(vector, space, n_shape, n_texture, f"{space} mode {mode + 1}")


def _mode_counts(model):
    sm = getattr(model, "shape_model", model)
    levels = getattr(model, "levels", None)
    n_texture = levels[-1].texture.n_modes if levels and hasattr(levels[-1], "texture") else 0
    return sm.n_modes, n_texture


def learn_direction(coordinates: ArrayLike, labels, *, space: str = "shape", n_shape: int | None = None,
                    positive=None, name: str = "") -> Direction:
    """The change of coordinates that best explains `labels`.

    Parameters
    ----------
    coordinates : (M, K) array_like
        One face per row (shape, texture, or shape then texture coordinates, as `space` says).
    labels : sequence of M numbers, or of M values of two classes
        A number per face (the direction is the change per unit), or a class per face (strings,
        booleans, ...; the direction goes from the other class to `positive`).
    space : {"shape", "texture", "joint"}
    n_shape : int, optional
        For ``"joint"``: how many of the columns are shape coordinates.
    positive : optional
        The class the direction points to (by default the last of the two in sorted order).

    Raises
    ------
    ShapeError
        For labels of another length than the coordinates, or coordinates that are not ``(M, K)``.
    ParameterError
        For labels of one value only, more than two classes, or a `positive` class not among them.
    """
    space = as_choice(space, SPACES, "space")
    x = as_samples(coordinates, "coordinates")
    labels = list(labels) if not isinstance(labels, np.ndarray) else list(labels.tolist())
    if len(labels) != len(x):
        raise ShapeError(f"labels: {len(labels)} given for {len(x)} faces")
    y = _numeric_labels(labels, positive)
    if np.ptp(y) == 0:
        raise ParameterError("labels: all equal; there is nothing to explain")
    yc = y - y.mean()
    vector = yc @ (x - x.mean(axis=0)) / (yc @ yc)
    k = x.shape[1]
    if space == "shape":
        n_s, n_t = k, 0
    elif space == "texture":
        n_s, n_t = 0, k
    else:
        n_s = as_count(n_shape, "n_shape", 0, k) if n_shape is not None else None
        if n_s is None:
            raise ParameterError("n_shape: give the number of shape columns of joint coordinates")
        n_t = k - n_s
    return Direction(vector, space, n_s, n_t, name)


def _numeric_labels(labels, positive):
    numbers = all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
                  for v in labels)
    if numbers and positive is None:
        y = np.array(labels, dtype=np.float64)
        if not np.all(np.isfinite(y)):
            raise ParameterError("labels: contain NaN or inf")
        return y
    try:
        classes = sorted(set(labels))
    except TypeError:
        raise ParameterError("labels: expected numbers or values of two classes that sort") from None
    if len(classes) != 2:
        raise ParameterError(f"labels: expected two classes, got {len(classes)} ({classes[:5]!r:.120})")
    if positive is None:
        positive = classes[1]
    if positive not in classes:
        raise ParameterError(f"positive: {positive!r} is not one of the classes {classes!r:.120}")
    return np.array([1.0 if v == positive else 0.0 for v in labels])


_MODE_EDIT = re.compile(r"^\s*(\d+)\s*=\s*([+-]?[0-9.]+(?:[eE][+-]?\d+)?)\s*$")


def parse_mode_edit(text: str) -> tuple[int, float]:
    """``"MODE=STEPS"`` (``"1=+2"``: two sigmas along mode 1, 1-based) as ``(mode, steps)``, the mode
    0-based; also ``"FILE=STEPS"`` for attribute files, via :func:`parse_step`.

    Raises
    ------
    ParameterError
        For anything else, a mode 0 or a non-finite step.
    """
    if not isinstance(text, str):
        raise ParameterError(f"mode edit: expected MODE=STEPS (e.g. 1=+2), got {text!r:.80}")
    m = _MODE_EDIT.match(text)
    if not m:
        raise ParameterError(f"mode edit {text!r:.80}: expected MODE=STEPS, a mode number from 1 and a step in "
                             f"sigmas (e.g. 1=+2)")
    mode, steps = int(m.group(1)), float(m.group(2))
    if mode < 1 or not math.isfinite(steps):
        raise ParameterError(f"mode edit {text!r:.80}: modes are numbered from 1 and steps are finite")
    return mode - 1, steps


def parse_step(text: str) -> tuple[str, float]:
    """``"FILE=STEPS"`` (the last ``=`` splits) as ``(file, steps)``.

    Raises
    ------
    ParameterError
        For text with no ``=``, an empty file name or a step that is not a finite number.
    """
    if not isinstance(text, str) or "=" not in text:
        raise ParameterError(f"attribute edit: expected FILE=STEPS (e.g. smile.json=+1), got {text!r:.80}")
    path, _, step = text.rpartition("=")
    try:
        steps = float(step)
    except ValueError:
        steps = math.nan
    if not path or not math.isfinite(steps):
        raise ParameterError(f"attribute edit {text!r:.80}: expected FILE=STEPS with a finite number of steps")
    return path, steps
