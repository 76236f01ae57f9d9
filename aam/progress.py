"""Progress bars (tqdm) that cost nothing when switched off."""

from tqdm import tqdm

__all__ = ["progress"]


class _Silent:
    """Stands in for a tqdm bar: iterates, counts nothing, prints nothing."""

    def __init__(self, iterable):
        self.iterable = iterable

    def __iter__(self):
        return iter(self.iterable)

    def update(self, n=1):
        pass

    def set_postfix(self, *args, **kwargs):
        pass

    def close(self):
        pass


def progress(iterable=None, total=None, desc=None, enabled=True, unit="img"):
    """A tqdm progress bar over `iterable` (or a manual one of `total`), or a silent stand-in."""
    if not enabled:
        return _Silent(iterable if iterable is not None else ())
    return tqdm(iterable, total=total, desc=desc, unit=unit)
