"""Progress bars (tqdm) that cost nothing when switched off.

Examples
--------
>>> [i * i for i in progress(range(4), desc="squares", enabled=False)]     # silent: just iterates
[0, 1, 4, 9]
>>> bar = progress(total=10, desc="work", enabled=False)                     # a manual bar
>>> bar.update(5)
>>> bar.close()
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

__all__ = ["progress"]


class _Silent:
    """Stands in for a tqdm bar: iterates, counts nothing, prints nothing."""

    def __init__(self, iterable: Iterable):
        self.iterable = iterable

    def __iter__(self) -> Iterator:
        return iter(self.iterable)

    def update(self, n: float = 1) -> None:
        pass

    def set_postfix(self, *args, **kwargs) -> None:
        pass

    def close(self) -> None:
        pass


def progress(iterable: Iterable | None = None, *, total: int | None = None, desc: str | None = None,
             enabled: bool = True, unit: str = "img"):
    """A tqdm progress bar over `iterable` (or a manual one of `total`), or a silent stand-in.

    Parameters
    ----------
    iterable : iterable, optional
        What to iterate over; omit it for a bar advanced by ``update(n)``.
    total : int, optional
        Number of steps of a manual bar (or of `iterable`, if it has no length).
    desc : str, optional
        Label in front of the bar.
    enabled : bool
        False gives a stand-in with the same methods (``update``,
        ``set_postfix``, ``close``) that prints nothing.
    unit : str
        What a step is, as the bar shows it.
    """
    if not enabled:
        return _Silent(iterable if iterable is not None else ())
    return _bar_class()(iterable, total=total, desc=desc, unit=unit, miniters=1)


_BAR = None


def _bar_class():
    """tqdm's bar without its monitor thread, so that a process that shows a bar stays on one thread and
    a pool can fork its workers from it (:func:`aam.process_pool.forks_here`). The thread redraws bars
    that have learnt to skip redraws; ours are made with ``miniters=1``, and check the time at every
    step instead. Imported on first use: tqdm's import (0.1 s) is a tenth of a first fit's time."""
    global _BAR
    if _BAR is None:
        from tqdm import tqdm

        class Bar(tqdm):
            monitor_interval = 0

        _BAR = Bar
    return _BAR
