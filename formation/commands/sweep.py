"""``formation sweep``: admissibility (and verdict fractions) over a parameter grid (campaigns.sweep)."""

from __future__ import annotations

import argparse

from campaigns.sweep import MAX_POINTS, MAX_RUNS, run_sweep

from .. import common
from .ensemble import add_execution_options, interrupted

__all__ = ["NAME", "register", "run"]

NAME = "sweep"


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``formation sweep``."""
    p = subparsers.add_parser(NAME, help="admissibility conditions (and verdict fractions) over a parameter grid",
                              description="Evaluate every admissibility condition's margin over the grid "
                                          "(no simulation); with --runs R also an ensemble of R runs per point.")
    common.add_scenario_argument(p)
    common.add_scenario_options(p, seed=False)
    p.add_argument("--grid", action="append", default=[], required=True, metavar="NAME=START:STOP:COUNT",
                   help="a parameter and its values (numpy.linspace); repeatable")
    p.add_argument("--runs", type=int, default=0, metavar="R", help="runs per grid point (default 0)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed (default 0)")
    p.add_argument("--confidence", type=float, default=0.95, help="confidence of the intervals")
    p.add_argument("--yes", action="store_true", help=f"allow more than {MAX_POINTS} grid points, {MAX_RUNS} runs in all")
    add_execution_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the sweep; 0 when done."""
    base = common.load_scenario(args)
    try:
        summary = run_sweep(base, args.grid, out=args.out, runs=args.runs, yes=args.yes, semantics=args.semantics,
                            seed=args.seed, confidence=args.confidence, workers=args.workers,
                            scheduler=args.scheduler, force=args.force,
                            progress=common.campaign_progress(args))
    except KeyboardInterrupt:
        return interrupted(NAME, args.out)
    print(f"{summary['points']} grid points, {summary['admissible_points']} admissible; wrote {args.out}/grid.csv")
    return 0
