"""The argument checks the synthetic generators share: seeds, sizes, counts, parameter records.

Each returns the argument in the form the generators use, or raises
:class:`~aam.errors.SyntheticError` naming it.

Examples
--------
>>> from aam.synthetic.arguments import as_count, as_size
>>> as_size((320, 240))
(320, 240)
>>> as_count(-1, "n_frames")
Traceback (most recent call last):
    ...
aam.errors.SyntheticError: n_frames: expected an integer >= 0, got -1
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import SyntheticError

__all__ = ["as_rng", "child_rngs", "as_size", "as_parameters", "as_nonnegative", "as_count"]


def as_rng(rng: int | np.random.Generator | None) -> np.random.Generator:
    """`rng` as a generator: a Generator as it is, a seed (or None: fresh entropy) through ``default_rng``."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (bool, np.bool_)):
        raise SyntheticError(f"rng: expected an int seed or a numpy Generator, got {rng!r}")
    try:
        return np.random.default_rng(rng)
    except (TypeError, ValueError) as exc:
        raise SyntheticError(f"rng: expected an int seed or a numpy Generator ({exc})") from None


def child_rngs(rng: np.random.Generator, n: int) -> list[np.random.Generator]:
    """`n` independent generators drawn from `rng` (always the same number of draws)."""
    seeds = rng.integers(0, 2 ** 63, size=n)
    return [np.random.default_rng(int(s)) for s in seeds]


def as_size(image_size: Sequence[int], name: str = "image_size") -> tuple[int, int]:
    """`image_size` as ``(width, height)``, two integers of at least 16."""
    try:
        w, h = (int(v) for v in image_size)
        ok = all(float(v) == int(v) for v in image_size)
    except (TypeError, ValueError):
        raise SyntheticError(f"{name}: expected (width, height), got {image_size!r}") from None
    if not ok or w < 16 or h < 16:
        raise SyntheticError(f"{name}: expected two integers >= 16 (width, height), got {image_size!r}")
    return w, h


def as_parameters(value: object, cls: type, name: str) -> object:
    """`value` as an instance of the dataclass `cls`: None gives the defaults, a dict its fields."""
    if value is None:
        return cls()
    if isinstance(value, dict):
        return cls(**value)
    if not isinstance(value, cls):
        raise SyntheticError(f"{name}: expected a {cls.__name__} or a dict, got {type(value).__name__}")
    return value


def as_nonnegative(value: float, name: str) -> float:
    """`value` as a finite float >= 0 (a sigma, an amplitude)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SyntheticError(f"{name}: expected a number, got {value!r}") from None
    if not (v >= 0 and math.isfinite(v)):
        raise SyntheticError(f"{name}: expected a finite number >= 0, got {value!r}")
    return v


def as_count(n: int, name: str = "n") -> int:
    """`n` as an int >= 0 (a count or a seed; bools and floats refused)."""
    if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 0:
        raise SyntheticError(f"{name}: expected an integer >= 0, got {n!r}")
    return int(n)
