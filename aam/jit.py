"""How the library's inner loops are compiled: numba, with one set of flags.

Each concept keeps its compiled loops in its own module, beside the numpy
code they serve (the warp's sampling in :mod:`aam.warp.sampling`, the
shape projection in :mod:`aam.shape_model`, a fitting step's bookkeeping
in :mod:`aam.fitting.hypotheses`, ...). They replace a handful of numpy
calls on arrays of a few thousand values, run every iteration of every
fit, where the calls' overheads and temporaries cost more than the
arithmetic. Every one is compiled with :func:`kernel`, so the flags are
decided here once: compiled once, cached on disk next to the package, and
free of the GIL.
"""

from __future__ import annotations

from numba import njit

__all__ = ["FASTMATH", "kernel"]

#: Fast-math flags: reassociation (so sums vectorise), not the no-NaN / no-inf
#: assumptions (a diverging fit shows itself by non-finite values).
FASTMATH = {"reassoc", "contract", "nsz", "arcp"}


def kernel(function=None, *, fast: bool = True, error_model: str = "python", inline: str = "never"):
    """Compile `function` with the library's numba flags: ``@kernel`` or ``@kernel(fast=False)``.

    Parameters
    ----------
    fast : bool
        Allow the :data:`FASTMATH` reassociations (off where the order of a
        sum or a branch on NaN matters).
    error_model : {"python", "numpy"}
        ``"numpy"``: a division by zero gives inf or NaN instead of raising
        (where a collapsed shape or a singular system must show as
        non-finite values rather than an exception).
    inline : {"never", "always"}
        ``"always"`` inlines a small helper into its callers (it is then not
        cached on its own).
    """
    options = {"nogil": True, "error_model": error_model}
    if fast:
        options["fastmath"] = FASTMATH
    if inline == "always":
        options["inline"] = "always"
    else:
        options["cache"] = True

    def decorate(f):
        return njit(**options)(f)

    return decorate if function is None else decorate(function)
