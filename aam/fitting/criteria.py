"""Termination of an iterative fit: OpenCV's criteria tuple ``(type, max_iter, eps)``.

Examples
--------
>>> import cv2
>>> parse_criteria((cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.2))
(30, 0.2)
>>> parse_criteria((cv2.TERM_CRITERIA_COUNT, 5, 0))
(5, 0.0)
"""

from __future__ import annotations

import cv2

from ..errors import ParameterError

__all__ = ["DEFAULT_CRITERIA", "parse_criteria"]

#: Per level: at most 30 iterations, stop when the landmarks move less than 0.2
#: frame pixels (~0.3% of the face). Cross-validation inside the training
#: sets, eps 0.1 / 0.2 / 0.3: aic IMM 0.0274 / 0.0274 / 0.0273, LFPW 0.0360 /
#: 0.0359 / 0.0363; poic IMM 0.0290 / 0.0289 / 0.0288, LFPW 0.0491 / 0.0492 /
#: 0.0494; a poic fit takes 0.87x the time at 0.2 and 0.81x at 0.3.
DEFAULT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 30, 0.2)


def parse_criteria(criteria: tuple | None, default: tuple = DEFAULT_CRITERIA) -> tuple[int, float]:
    """``(max_iter, eps)`` from an OpenCV criteria tuple ``(type, max_iter, eps)`` (`default` for None).

    `eps` is the mean landmark motion, in pixels of each level's reference
    frame, below which that level stops: coarse levels, whose pixels are
    larger, stop sooner in image terms. Without ``TERM_CRITERIA_COUNT`` a
    level runs at most 1000 iterations; without ``TERM_CRITERIA_EPS`` it
    never stops early.

    Raises
    ------
    ParameterError
        For anything but such a tuple, a type with neither flag, a negative
        `max_iter` or an `eps` that is not positive.
    """
    if criteria is None:
        criteria = default
    try:
        kind, max_iter, eps = criteria
        kind, max_iter, eps = int(kind), int(max_iter), float(eps)
    except (TypeError, ValueError):
        raise ParameterError(f"criteria: expected (type, max_iter, eps), got {criteria!r}") from None
    use_count = bool(kind & cv2.TERM_CRITERIA_COUNT)
    use_eps = bool(kind & cv2.TERM_CRITERIA_EPS)
    if not (use_count or use_eps):
        raise ParameterError("criteria: type must include TERM_CRITERIA_COUNT and/or TERM_CRITERIA_EPS")
    if use_count and max_iter < 0:
        raise ParameterError(f"criteria: max_iter must be >= 0, got {max_iter}")
    if use_eps and not eps > 0:
        raise ParameterError(f"criteria: eps must be > 0, got {eps}")
    return (max_iter if use_count else 1000), (eps if use_eps else 0.0)
