"""``formation ensemble``: how often every verdict holds over perturbed runs (campaigns.ensemble)."""

from __future__ import annotations

import argparse
import sys

from campaigns.execute import MAX_CAMPAIGN_RUNS, SchedulerError

from .. import common

__all__ = ["NAME", "register", "run", "add_execution_options", "interrupted", "run_rare_event"]

NAME = "ensemble"
#: Exit status of an interrupted campaign (128 + SIGINT).
EXIT_INTERRUPTED = 130
#: Value of a bare ``--rare``: the objective is the formula of ``--spec``.
RARE_SPEC = ""


def add_execution_options(p: argparse.ArgumentParser) -> None:
    """``--workers W | --scheduler ADDRESS``, ``--force`` and ``--out DIR`` of a campaign."""
    ex = p.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=int, default=None, metavar="W",
                    help="1: in this process without Dask; W > 1: a Dask LocalCluster of W processes "
                         "(default: one per core)")
    ex.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="an existing Dask scheduler (tcp://HOST:PORT, started with 'dask scheduler' and "
                         "'dask worker ADDRESS')")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="campaign folder: results store (resumed by the same command) and outputs")
    p.add_argument("--force", action="store_true", help="discard the store of another campaign spec in DIR")
    common.add_progress_option(p)


def interrupted(command: str, out) -> int:
    """One line on Ctrl-C; the store keeps every finished chunk."""
    print(f"formation {command}: interrupted; finished chunks are kept in {out}/store, "
          "run the same command again to resume", file=sys.stderr)
    return EXIT_INTERRUPTED


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``formation ensemble``."""
    p = subparsers.add_parser(NAME, help="verdict frequencies with Clopper-Pearson intervals over perturbed runs",
                              description="Run N perturbed runs of SCENARIO and report, for every bound x "
                                          "follower, Zeno verdict, final mode, 'finished' and 'no_contact', "
                                          "the fraction of the runs where it applied in which it holds, "
                                          "with its exact interval (not evaluable if it applied in none). "
                                          "Resumable: the same command continues an interrupted campaign.")
    common.add_scenario_argument(p)
    common.add_scenario_options(p, seed=False)
    p.add_argument("--runs", type=int, required=True, metavar="N", help="number of runs (maximum with --half-width)")
    p.add_argument("--perturb", action="append", default=[], metavar="SPEC",
                   help="seed | poses=M | headings=A | NAME=LO:HI (repeatable; default: seed)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed (default 0)")
    p.add_argument("--check-rate", type=float, default=None, metavar="R",
                   help="fraction of runs whose trace is checked to be a solution of the model (default "
                        "0.02 sampled, 0.1 continuous; 1 checks every run); failing runs are left out")
    p.add_argument("--confidence", type=float, default=0.95, help="confidence of the intervals (default 0.95)")
    p.add_argument("--half-width", type=float, default=None, metavar="H",
                   help="stop early once every interval is narrower than 2H (Bonferroni over fixed looks)")
    p.add_argument("--yes", action="store_true",
                   help=f"allow more than {MAX_CAMPAIGN_RUNS} runs (refused otherwise, with an estimate)")
    rare = p.add_argument_group("rare events (docs/rare-events.md; needs the 'rare' extra)")
    rare.add_argument("--rare", nargs="?", const=RARE_SPEC, default=None, metavar="BOUND[:FOLLOWER]",
                      help="estimate P(robustness < L) by subset simulation, for a bound of the registry "
                           "(0-based follower; the minimum over followers without it) or, with --spec, a "
                           "formula; --runs is then the samples per level and --perturb takes poses=M, "
                           "headings=A, NAME=LO:HI, disturbance=K (not seed)")
    rare.add_argument("--spec", default=None, metavar="FORMULA", help="the STL formula of --rare")
    rare.add_argument("--level", type=float, default=0.0, metavar="L", help="the level L (default 0: a violation)")
    rare.add_argument("--max-levels", type=int, default=None, metavar="K",
                      help="most intermediate levels before stopping with a bound (default "
                           "campaigns.rare.MAX_LEVELS, 1e-12 at p0 = 0.1)")
    add_execution_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the ensemble; 0 when done (verdict fractions are findings, not failures)."""
    if args.rare is not None or args.spec is not None:
        return run_rare_event(args)
    from campaigns.ensemble import run_ensemble

    base = common.load_scenario(args)
    try:
        summary = run_ensemble(base, runs=args.runs, out=args.out, semantics=args.semantics,
                               perturb=args.perturb, seed=args.seed, confidence=args.confidence,
                               half_width=args.half_width, workers=args.workers, scheduler=args.scheduler,
                               force=args.force, progress=common.campaign_progress(args),
                               check_rate=args.check_rate, yes=args.yes)
    except KeyboardInterrupt:
        return interrupted(NAME, args.out)
    low = [v for v in summary["verdicts"] if v["fraction"] is not None and v["fraction"] < 1]
    ne = [v for v in summary["verdicts"] if v["fraction"] is None]
    failed = summary.get("solution_failed") or []
    print(f"{summary['runs']} runs, {len(summary['verdicts'])} verdicts, {len(low)} not holding in every run "
          f"where they applied, {len(ne)} not evaluable (applied in no run); "
          f"wrote {args.out}/summary.json, runs.csv, report.html")
    chk = summary["solution_check"]
    print(f"  solution check: {chk['checked']} of {summary['runs']} runs checked (rate {chk['rate']:g}), "
          f"{len(chk['failed'])} not solutions of the model")
    if failed:
        print(f"  {len(failed)} runs failed the solution check, left out of every verdict: "
              f"{', '.join(map(str, failed))}")
    for v in low:
        print(f"  {v['id']} {v['robot'] or ''}: {v['holds']}/{v['applicable']} (of {v['runs']}) = "
              f"{v['fraction']:.3f} [{v['ci'][0]:.3f}, {v['ci'][1]:.3f}]")
    return 0


def run_rare_event(args: argparse.Namespace) -> int:
    """``--rare``: P(robustness < L) by subset simulation (campaigns.rare); 0 when done."""
    from campaigns.rare import MAX_LEVELS, run_rare

    if args.spec is None and args.rare in (None, RARE_SPEC):
        raise common.UsageError("--rare needs BOUND[:FOLLOWER] or --spec FORMULA")
    if args.spec is not None and args.rare not in (None, RARE_SPEC):
        raise common.UsageError(f"--rare = {args.rare!r} and --spec: give one objective, a bound or a formula")
    if args.spec is not None and args.rare is None:
        raise common.UsageError("--spec is the formula of --rare: write --rare --spec FORMULA")
    if args.half_width is not None:
        raise common.UsageError("--half-width does not apply to --rare (subset simulation has its own "
                                "coefficient of variation)")
    base = common.load_scenario(args)
    bound = None if args.spec is not None else args.rare
    max_levels = MAX_LEVELS if args.max_levels is None else args.max_levels
    try:
        summary = run_rare(base, out=args.out, runs=args.runs, level=args.level, bound=bound, spec=args.spec,
                           perturb=args.perturb, semantics=args.semantics, seed=args.seed,
                           max_levels=max_levels, confidence=args.confidence, workers=args.workers,
                           scheduler=args.scheduler, force=args.force, progress=common.campaign_progress(args),
                           check_rate=args.check_rate, yes=args.yes)
    except KeyboardInterrupt:
        return interrupted(NAME, args.out)
    except SchedulerError as exc:
        raise common.UsageError(str(exc)) from None
    r = summary["rare"]
    what = f"P({summary['objective']['text']} robustness < {summary['level']:g})"
    if r["reached"]:
        print(f"{what} = {r['probability']:.3g}, cv {r['cv']:.2g} (correlated-levels bound "
              f"{r['cv_upper']:.2g}), {summary['confidence']:g} interval [{r['interval'][0]:.3g}, "
              f"{r['interval'][1]:.3g}]; {r['simulations']} simulations, {len(r['levels'])} levels")
    else:
        print(f"{what} <= {r['bound']:.3g}; {r['simulations']} simulations, {len(r['levels'])} levels")
    for m in summary["messages"]:
        print(f"  {m}")
    runs = [f["run"] for f in r["failing"]]
    print(f"  most likely failing runs {', '.join(map(str, runs))} (formation export {args.out} --run K "
          f"--out FILE.toml); wrote {args.out}/summary.json, runs.csv, report.html")
    return 0
