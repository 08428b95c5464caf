"""Entry point of the ``formation`` console script and of ``python -m formation``.

Importing the toolkit takes seconds (numpy, scipy, sympy, numba, Dask); a
Ctrl-C in that time would end in a ``KeyboardInterrupt`` traceback from
inside some import. Here it ends as a Ctrl-C during a command does: exit
status 130 and one line (:func:`formation.cli.main` handles the rest).
"""

import sys

__all__ = ["main", "EXIT_INTERRUPTED"]

#: 128 + SIGINT, as :data:`formation.cli.EXIT_INTERRUPTED` (not imported: it is what may be interrupted).
EXIT_INTERRUPTED = 130


def main() -> int:
    """Import :mod:`formation.cli` and run its ``main``; 130 and one line if interrupted while importing."""
    try:
        from .cli import main as run
    except KeyboardInterrupt:
        print("formation: interrupted while starting; nothing was done", file=sys.stderr)
        return EXIT_INTERRUPTED
    return run()
