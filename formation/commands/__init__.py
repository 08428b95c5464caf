"""The subcommands of ``formation``, one module each.

Contract of a command module (add it to `COMMANDS`, one line):

1. ``NAME`` (str): the subcommand's name.
2. ``register(subparsers) -> argparse.ArgumentParser``: add its subparser
   (``subparsers.add_parser(NAME, help=..., description=...)``) with the
   shared options of :mod:`formation.common`, and return it.
3. ``run(args) -> int``: do the work and return the exit status (0 success,
   1 a verdict failed).  Load the scenario once
   (:func:`formation.common.load_scenario`), check the output location and
   the budget before any work, write folders only through
   :func:`formation.common.output_dir`.  Raise the domain errors
   (``ScenarioError``, ``ParameterError``, ``TraceFormatError``,
   :class:`formation.common.UsageError`, ...) instead of printing them:
   :func:`formation.cli.main` alone maps them to exit 2 and Ctrl-C to 130.
4. Call the lower packages through their plain functions (scenarios, traces,
   paths): never pass them the ``argparse.Namespace``.
"""

from . import check, ensemble, export, falsify, report, sensitivity, simulate, sweep, verify, zeno

__all__ = ["COMMANDS"]

#: Subcommands in the order ``formation --help`` lists them.
COMMANDS = [
    simulate,
    check,
    report,
    zeno,
    falsify,
    ensemble,
    sweep,
    export,
    verify,
    sensitivity,
]
