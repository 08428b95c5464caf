"""The ``formation`` command line: the top layer of the toolkit (docs/design.md §1 and §12).

This package owns the argument parser, every subcommand, the loading of a
scenario (once per command), the checks of the output location before any
work, and the one mapping of domain errors to exit statuses:

==== =====================================================================
0    success
1    a verdict failed (a condition, a Zeno finding, a run that did not finish)
2    bad input or an unusable output location (one line on stderr)
130  interrupted (Ctrl-C); nothing partial is left behind
==== =====================================================================

It is the only package that may import all the others (``hybrid``,
``formation_model``, ``proofs``, ``reports``, ``campaigns``); none of them
imports it. ``formation`` (console script) and ``python -m formation`` both
call :func:`formation.entry.script`, whose :func:`formation.entry.main` imports
:mod:`formation.cli` (a Ctrl-C while importing is exit 130 and one line) and
runs :func:`formation.cli.main`.

Adding a subcommand: write ``formation/commands/NAME.py`` exposing ``NAME``,
``register(subparsers)`` and ``run(args)`` (see :mod:`formation.commands`),
using the shared helpers of :mod:`formation.common`, and add the module to
:data:`formation.commands.COMMANDS`.
"""

__all__ = ["build_parser", "main"]


def __getattr__(name):
    # formation.cli imports the whole toolkit (seconds): the console script
    # imports this package first, and formation.entry must be the one to import
    # it, so that a Ctrl-C meanwhile is exit 130 and one line
    if name in __all__:
        from . import cli
        return getattr(cli, name)
    raise AttributeError(f"module 'formation' has no attribute {name!r}")
