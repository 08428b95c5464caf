"""Entry point of the ``formation`` console script and of ``python -m formation``.

Importing the toolkit takes seconds (numpy, scipy, sympy, numba, Dask); a
Ctrl-C in that time would end in a ``KeyboardInterrupt`` traceback from
inside some import. Here it ends as a Ctrl-C during a command does: exit
status 130 and one line (:func:`formation.cli.main` handles the rest).
"""

import os
import sys

__all__ = ["main", "script", "EXIT_INTERRUPTED"]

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


def script() -> int:
    """The console script and ``python -m formation``: :func:`main`, and after
    an interrupt an exit without the interpreter's finalization.

    Everything of the command is already closed or removed then (its outputs
    by their context managers, Dask clusters by the campaigns); but a Ctrl-C
    that landed inside numba's LLVM bindings (loading the compiled kernels)
    leaves their finalizers raising at shutdown, a traceback after the one
    line of the interrupt.
    """
    code = main()
    if code == EXIT_INTERRUPTED:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code
