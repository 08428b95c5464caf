"""``formation sensitivity``: which uncertainty drives each bound (Sobol indices, campaigns.sensitivity).

::

    formation sensitivity SCENARIO --perturb SPEC ... --runs N --out DIR [--seed S] [--confidence C]
                          [--workers W | --scheduler ADDR] [--force]

Writes ``DIR/summary.json`` (first-order and total indices with bootstrap
intervals per bound x follower and switch count), ``runs.csv``,
``report.html`` / ``report.md`` / ``figures/sobol_indices.png`` and the
resumable ``store/``. Contract: docs/rare-events.md.
"""

from __future__ import annotations

import argparse

from campaigns.execute import MAX_CAMPAIGN_RUNS, SchedulerError

from .. import common
from .ensemble import add_execution_options, interrupted

__all__ = ["NAME", "register", "run"]

NAME = "sensitivity"


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``formation sensitivity``."""
    p = subparsers.add_parser(
        NAME, help="Sobol indices of every bound's robustness and switch count over grouped perturbations",
        description="First-order and total Sobol indices (Saltelli's design, SALib, bootstrap intervals) of "
                    "every registry bound's margin and of the switch counts, per follower, over the groups "
                    "poses_i, headings, disturbance and each NAME=LO:HI. Needs the 'rare' extra.")
    common.add_scenario_argument(p)
    common.add_scenario_options(p, seed=False)
    p.add_argument("--runs", type=int, required=True, metavar="N",
                   help="budget of runs: N_base (G + 2) are made, N_base the largest power of 2 that fits")
    p.add_argument("--perturb", action="append", default=[], metavar="SPEC",
                   help="poses=M | headings=A | NAME=LO:HI | disturbance=K (repeatable)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="scrambles the Sobol' sequence (default 0)")
    p.add_argument("--confidence", type=float, default=0.95, help="confidence of the bootstrap intervals")
    p.add_argument("--check-rate", type=float, default=None, metavar="R",
                   help="fraction of runs checked to be solutions of the model (default as ensemble)")
    p.add_argument("--yes", action="store_true", help=f"allow more than {MAX_CAMPAIGN_RUNS} runs")
    add_execution_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the sensitivity campaign; 0 when done."""
    from campaigns.sensitivity import run_sensitivity

    base = common.load_scenario(args)
    try:
        summary = run_sensitivity(base, out=args.out, runs=args.runs, perturb=args.perturb,
                                  semantics=args.semantics, seed=args.seed, confidence=args.confidence,
                                  workers=args.workers, scheduler=args.scheduler, force=args.force,
                                  progress=common.campaign_progress(args), check_rate=args.check_rate,
                                  yes=args.yes)
    except KeyboardInterrupt:
        return interrupted(NAME, args.out)
    except SchedulerError as exc:
        raise common.UsageError(str(exc)) from None
    ev = [e for e in summary["indices"] if e["evaluable"]]
    print(f"{summary['runs']} runs (N = {summary['base_samples']}, groups {', '.join(summary['groups'])}); "
          f"{len(ev)} of {len(summary['indices'])} outputs evaluable; wrote {args.out}/summary.json, report.html")
    for e in ev:
        k = max(range(len(e["groups"])), key=lambda j: e["ST"][j])
        print(f"  {e['id']} {e['robot']}: driven by {e['groups'][k]} (S_T = {e['ST'][k]:.2f} "
              f"+- {e['ST_conf'][k]:.2f}, S = {e['S1'][k]:.2f})")
    return 0
