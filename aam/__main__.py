"""``python -m aam`` and the ``aam`` command."""

import sys

from .process_pool import start_for_arguments


def run() -> int:
    """The ``aam`` command: a process pool's server, when the arguments ask for one, starts importing
    first (:func:`aam.process_pool.start_for_arguments`), while the command itself does."""
    start_for_arguments(sys.argv[1:])
    from .cli import main
    return main()


if __name__ == "__main__":
    sys.exit(run())
