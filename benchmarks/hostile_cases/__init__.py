"""Hostile inputs, one module per family of them, run by ``benchmarks/hostile_inputs.py``.

Each module defines ``cases(folder) -> list[Case]``: `folder` is an empty
scratch folder the cases may fill with files. A case's `run` is called with
no arguments in a child process; what it must do is its `expect`:

- ``"error"``: raise an ``aam.AAMError`` (a named error of the library's own);
- ``"ok"``: return normally (valid, if unusual, input);
- ``"exit"``: return a process exit status (a CLI run through ``aam.cli.main``)
  that is 1 or 2, having written one line to stderr and no traceback.

Anything else -- another exception, a hang (past the runner's time limit),
memory exhaustion (past its memory limit), a crash of the process -- is
counted against the library.
"""

from dataclasses import dataclass
from typing import Callable

__all__ = ["Case"]


@dataclass
class Case:
    name: str
    run: Callable[[], object]
    expect: str = "error"
