"""The ``formation`` parser and the one mapping of errors to exit statuses.

::

    formation simulate SCENARIO [--semantics continuous|sampled] [--duration T] [--seed S]
                                [--set NAME=VALUE ...] --out DIR [--force] [--max-trace-mb MB]
    formation check    SCENARIO [--set NAME=VALUE ...] [--json]
                                [--certify [--free NAME=LO:HI ...] [--condition ID] [--resolution EPS] [--out DIR]]
    formation check    --verify-certificate FILE
    formation report   SCENARIO [--semantics ...] [--set NAME=VALUE ...] [--trace DIR] [--ensemble N]
                                [--perturb SPEC ...] [--workers W | --scheduler ADDR] --out DIR [--force]
    formation zeno     DIR|TRACE.npz|SCENARIO [--json] [--semantics ...] [--set NAME=VALUE ...]
    formation falsify  SCENARIO (--bound ID[:FOLLOWER] | --spec FORMULA) [--over SPEC ...]
                                [--optimizer random|de|cma] [--budget N] [--trials T] [--seed S]
                                [--workers W | --scheduler ADDR] --out DIR [--force]
    formation ensemble SCENARIO --runs N [--perturb SPEC ...] [--seed S] [--check-rate R]
                                [--confidence C] [--half-width H]
                                [--rare [BOUND[:FOLLOWER]] [--spec FORMULA] [--level L] [--max-levels K]]
                                [--workers W | --scheduler ADDR]
                                --out DIR [--force]
    formation sweep    SCENARIO (--grid NAME=START:STOP:COUNT ... [--runs R] [--seed S]
                                | --pave NAME=LO:HI ... [--free NAME=LO:HI ...] [--condition ID] [--resolution EPS])
                                [--workers W | --scheduler ADDR] --out DIR [--force]
    formation export   DIR --run K --out FILE.toml [--force]
    formation verify   DIR|TRACE.npz [--factor F] [--json]
    formation sensitivity SCENARIO --perturb SPEC ... --runs N [--seed S] [--confidence C]
                                [--workers W | --scheduler ADDR] --out DIR [--force]

One module of :mod:`formation.commands` per command (``COMMANDS``, in this
order); ``formation COMMAND --help`` gives every option. The campaign
commands also take ``--yes`` (above their run limit).

Exit statuses: 0 success; 1 a verdict failed; 2 bad input or an unusable
output location, with one line ``formation CMD: error: MESSAGE`` on stderr;
130 interrupted (one line saying what was interrupted and what was kept).
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings

import hybrid
from formation_model.scenario import ScenarioError
from hybrid.atomic import OutputError
from proofs.params import ParameterError

from .commands import COMMANDS
from .common import UsageError, error

__all__ = ["build_parser", "main", "INPUT_ERRORS", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED"]

EXIT_OK = 0
EXIT_FAILED = 1       # a verdict failed
EXIT_USAGE = 2        # bad input or unusable output location (argparse uses 2 too)
EXIT_INTERRUPTED = 130  # 128 + SIGINT, the shells' convention

#: The domain errors that mean "bad input" (exit 2, one line).  Any other
#: exception is a bug and keeps its traceback.
INPUT_ERRORS = (ScenarioError, ParameterError, hybrid.TraceFormatError, hybrid.DeclarationError,
                UsageError, OutputError, OSError)


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``formation``, one subparser per module of `COMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="formation",
        description="Model, simulate and verify the supervisory leader-follower controller of "
                    "Guerra, Efimov, Zheng, Perruquetti (IFAC MICNON 2015).",
        epilog="exit status: 0 success, 1 a verdict failed, 2 bad input or unusable output, 130 interrupted")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        p = module.register(sub)
        p.set_defaults(run=module.run)
    return parser


def _message(exc: BaseException) -> str:
    if isinstance(exc, OSError) and not isinstance(exc, OutputError) and exc.strerror:
        return f"{exc.filename}: {exc.strerror}" if exc.filename else exc.strerror
    return str(exc)


def _interrupted(args: argparse.Namespace, out_existed: bool) -> str:
    out = getattr(args, "out", None)
    if out is None:
        return "interrupted; nothing was written"
    if out_existed:
        return f"interrupted; the earlier contents of {out!r} are unchanged"
    return f"interrupted; nothing was written to {out!r}"


def _exists(path) -> bool:
    try:
        return path is not None and os.path.exists(path)
    except (OSError, ValueError):
        return False


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``formation`` console script and of ``python -m formation``.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 success, 1 a verdict failed, 2 bad input or unusable
        output location, 130 interrupted.
    """
    args = None
    out_existed = False
    try:
        args = build_parser().parse_args(argv)
        out_existed = _exists(getattr(args, "out", None))
        # numpy's overflow/invalid-value warnings repeat, with internal file
        # names, what a run's status says (non_finite, solver_failed); the
        # library keeps them for its callers
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return args.run(args)
    except INPUT_ERRORS as exc:
        error(getattr(args, "command", None), _message(exc))
        return EXIT_USAGE
    except KeyboardInterrupt:
        what = f"formation {args.command}" if args is not None else "formation"
        print(f"{what}: {_interrupted(args, out_existed) if args is not None else 'interrupted'}", file=sys.stderr)
        return EXIT_INTERRUPTED
