"""Exceptions raised by `aam`.

Every error derives from :class:`AAMError`; those caused by bad input also
derive from :class:`ValueError`, so ``except ValueError`` keeps working.
Each message names the file or argument at fault.
"""

__all__ = [
    "AAMError",
    "LandmarkFileError",
    "DatasetError",
    "ImageError",
    "ShapeError",
    "ModelFileError",
    "FitError",
]


class AAMError(Exception):
    """Base class of every exception raised by `aam`."""


class LandmarkFileError(AAMError, ValueError):
    """A landmark file (.pts, .asf, .ljson) is missing, malformed or inconsistent.

    Parameters
    ----------
    path : str or path-like
        The file at fault.
    message : str
        What is wrong.
    line : int, optional
        1-based line number of the problem, when it has one.
    """

    def __init__(self, path, message, line=None):
        self.path = str(path)
        self.line = line
        self.reason = message
        where = f"{self.path}, line {line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


class DatasetError(AAMError, ValueError):
    """A dataset folder has one or more bad files; ``problems`` lists them all."""

    def __init__(self, folder, problems):
        self.folder = str(folder)
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(
            f"{self.folder}: {len(self.problems)} problem(s) in the dataset:\n{lines}"
        )


class ImageError(AAMError, ValueError):
    """An image is unreadable, empty or of an unsupported type."""


class ShapeError(AAMError, ValueError):
    """A point set has the wrong shape, non-finite values or is degenerate."""


class ModelFileError(AAMError, ValueError):
    """A model file is truncated, of another format version, or not ours."""


class FitError(AAMError):
    """A fit could not be carried out (bad start, diverged beyond recovery)."""
