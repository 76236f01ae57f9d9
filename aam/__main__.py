"""``python -m aam`` and the ``aam`` command."""

import sys

from .process_pool import prepare_for_arguments


def run() -> int:
    """The ``aam`` command: readied first for the process pool its arguments ask for
    (:func:`aam.process_pool.prepare_for_arguments`), before it imports numpy."""
    prepare_for_arguments(sys.argv[1:])
    from .cli import main
    return main()


if __name__ == "__main__":
    sys.exit(run())
