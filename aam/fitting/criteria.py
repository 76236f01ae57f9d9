"""Termination of an iterative fit: OpenCV's criteria tuple ``(type, max_iter, eps)``.

Examples
--------
>>> import cv2
>>> parse_criteria((cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.2))
(30, 0.2)
>>> parse_criteria((cv2.TERM_CRITERIA_COUNT, 5, 0))
(5, 0.0)
>>> parse_criteria((cv2.TERM_CRITERIA_COUNT, 10 ** 9, 0))
Traceback (most recent call last):
aam.errors.ParameterError: criteria: max_iter: must be at most 10000 (aam.limits.MAX_ITERATIONS), got 1000000000
"""

from __future__ import annotations

import cv2

from ..errors import ParameterError, ParameterTypeError
from ..limits import MAX_ARRAY_VALUES, MAX_ITERATIONS
from ..validation import as_count, as_number

__all__ = ["DEFAULT_CRITERIA", "parse_criteria", "check_history_size", "EPS_ONLY_ITERATIONS"]

#: Per level: at most 30 iterations, stop when the landmarks move less than 0.2
#: frame pixels (~0.3% of the face). Cross-validation inside the training
#: sets, eps 0.1 / 0.2 / 0.3: aic IMM 0.0274 / 0.0274 / 0.0273, LFPW 0.0360 /
#: 0.0359 / 0.0363; poic IMM 0.0290 / 0.0289 / 0.0288, LFPW 0.0491 / 0.0492 /
#: 0.0494; a poic fit takes 0.87x the time at 0.2 and 0.81x at 0.3.
DEFAULT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.2)
#: Iterations per level of criteria without ``TERM_CRITERIA_COUNT``.
EPS_ONLY_ITERATIONS = 1000
_KNOWN_FLAGS = cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS
_PARSED = {}               # criteria tuples of plain ints and floats (equal ones are equally valid), parsed once
_MAX_PARSED = 64


def parse_criteria(criteria: tuple | None, default: tuple = DEFAULT_CRITERIA) -> tuple[int, float]:
    """``(max_iter, eps)`` from an OpenCV criteria tuple ``(type, max_iter, eps)`` (`default` for None).

    `eps` is the mean landmark motion, in pixels of each level's reference
    frame, below which that level stops: coarse levels, whose pixels are
    larger, stop sooner in image terms. Without ``TERM_CRITERIA_COUNT`` a
    level runs at most :data:`EPS_ONLY_ITERATIONS` iterations; without
    ``TERM_CRITERIA_EPS`` it never stops early. What a flag leaves unused is
    not read.

    Raises
    ------
    ParameterTypeError
        For anything but a 3-tuple (or list) of numbers, a type that is no integer.
    ParameterError
        For a type with neither flag (or others), a `max_iter` that is no integer in
        ``[0, MAX_ITERATIONS]`` or an `eps` that is not a finite positive number.
    """
    if criteria is None:
        criteria = default
    plain = type(criteria) is tuple and len(criteria) == 3 and type(criteria[0]) is int \
        and type(criteria[1]) is int and type(criteria[2]) in (int, float)
    if plain:
        parsed = _PARSED.get(criteria)
        if parsed is not None:
            return parsed
    parsed = _parse(criteria)
    if plain and len(_PARSED) < _MAX_PARSED:
        _PARSED[criteria] = parsed
    return parsed


def _parse(criteria):
    if not isinstance(criteria, (tuple, list)) or len(criteria) != 3:
        raise ParameterTypeError(f"criteria: expected (type, max_iter, eps), got {criteria!r}")
    kind, max_iter, eps = criteria
    kind = as_count(kind, "criteria: type")
    if not kind & _KNOWN_FLAGS or kind & ~_KNOWN_FLAGS:
        raise ParameterError(f"criteria: type must be TERM_CRITERIA_COUNT and/or TERM_CRITERIA_EPS, got {kind}")
    max_iter = as_count(max_iter, "criteria: max_iter", 0, MAX_ITERATIONS, "aam.limits.MAX_ITERATIONS") \
        if kind & cv2.TERM_CRITERIA_COUNT else EPS_ONLY_ITERATIONS
    eps = as_number(eps, "criteria: eps", 0.0, open_minimum=True) if kind & cv2.TERM_CRITERIA_EPS else 0.0
    return max_iter, eps


def check_history_size(max_iter: int, n_levels: int, n_points: int) -> None:
    """Refuse criteria whose iterations would record more landmarks than :data:`~aam.limits.MAX_ARRAY_VALUES`
    (a fit keeps each level's shape after every iteration).

    Raises
    ------
    ParameterError
        Naming the criteria's `max_iter` and the limit.
    """
    if max_iter * n_levels * n_points * 2 > MAX_ARRAY_VALUES:
        raise ParameterError(f"criteria: max_iter {max_iter} for {n_levels} level(s) of {n_points} landmarks is "
                             f"more than {MAX_ARRAY_VALUES} recorded values (aam.limits.MAX_ARRAY_VALUES)")
