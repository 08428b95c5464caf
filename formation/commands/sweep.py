"""``formation sweep``: admissibility (and verdict fractions) over a parameter grid (campaigns.sweep).

With ``--pave NAME=LO:HI`` twice, the plane is paved instead of sampled:
boxes proven inside, outside (by a named condition) or left on the boundary
(:mod:`proofs.certify`, docs/certify.md), written as ``paving.csv``,
``certificate.json``, ``summary.json`` and ``paving.png``.
"""

from __future__ import annotations

import argparse
import sys

from campaigns.execute import MAX_SWEEP_POINTS as MAX_POINTS
from campaigns.execute import MAX_SWEEP_RUNS as MAX_RUNS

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
    p.add_argument("--grid", action="append", default=[], metavar="NAME=START:STOP:COUNT",
                   help="a parameter and its values (numpy.linspace); repeatable; or --pave")
    p.add_argument("--pave", action="append", default=[], metavar="NAME=LO:HI",
                   help="pave the plane of two parameters with certified boxes (give it twice; docs/certify.md)")
    p.add_argument("--free", action="append", default=[], metavar="NAME=LO:HI",
                   help="with --pave: a parameter held as a whole interval (inside then holds for all its values)")
    p.add_argument("--condition", action="append", default=[], metavar="ID",
                   help="with --pave: pave these conditions (default: those that depend on the paved or free names)")
    p.add_argument("--resolution", type=float, default=None, metavar="EPS",
                   help="with --pave: smallest box side, a fraction of each range (default 1e-3)")
    p.add_argument("--runs", type=int, default=0, metavar="R", help="runs per grid point (default 0)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="campaign seed (default 0)")
    p.add_argument("--confidence", type=float, default=0.95, help="confidence of the intervals")
    p.add_argument("--yes", action="store_true",
                   help=f"allow more than {MAX_POINTS} grid points, {MAX_RUNS} runs in all, or a paving above its "
                        "box limit")
    add_execution_options(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the sweep; 0 when done."""
    if args.pave:
        return run_pave(args)
    if not args.grid:
        raise common.UsageError("give --grid NAME=START:STOP:COUNT (repeatable) or --pave NAME=LO:HI twice")
    for flag in ("free", "condition", "resolution"):
        if getattr(args, flag):
            raise common.UsageError(f"--{flag} applies to --pave only")
    from campaigns.sweep import run_sweep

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


def run_pave(args: argparse.Namespace) -> int:
    """``formation sweep SCENARIO --pave X=LO:HI --pave Y=LO:HI --out DIR``; 0 when written."""
    from hybrid.atomic import atomic_write_text
    from hybrid.jsonio import dumps
    from proofs import certificate
    from proofs import certify as certify_mod
    from proofs.params import validate, validate_variants
    from reports import paving as paving_report

    if len(args.pave) != 2 or args.grid or args.runs:
        raise common.UsageError("--pave NAME=LO:HI is given exactly twice (the plane), without --grid or --runs")
    base = common.load_scenario(args)
    vp = validate(base.params)
    variants = validate_variants(base.variants)
    plane = certify_mod.parse_free(args.pave, vp, flag="--pave")
    held = certify_mod.parse_free(args.free, vp)
    both = sorted(set(plane) & set(held))
    if both:
        raise common.UsageError(f"--free {both[0]}: already paved by --pave")
    conditions = args.condition or None
    if conditions is None:
        # the conditions that depend on the paved or held names; the others have one verdict on the plane
        _, instances, _ = certify_mod.build_problem(vp, variants, {**plane, **held})
        conditions = [i.id for i in instances if i.reads]
        independent = [i.id for i in instances if not i.reads]
    else:
        independent = []
    resolution = 1e-3 if args.resolution is None else args.resolution
    with common.output_dir(args, "paving") as tmp:
        try:
            cert = certify_mod.certify(vp, variants, {**plane, **held}, resolution=resolution, yes=args.yes,
                                       conditions=conditions, stop_at_witness=False, held=tuple(held),
                                       report_conditions=True)
        except certify_mod.LibraryMissing as exc:
            raise common.UsageError(str(exc)) from None
        for text in cert.warnings:
            print(f"formation: warning: {text}", file=sys.stderr)
        indep = []
        if independent:
            ind = certify_mod.certify(vp, variants, {**plane, **held}, resolution=1.0, conditions=independent,
                                      report_conditions=True)
            indep = [{"id": c["id"], "verdict": c["verdict"], "margin": c["enclosure"][0]} for c in ind.per_condition]
        xname, yname = cert.paving.variables[0].name, cert.paving.variables[1].name
        curves = certify_mod.boundary_curves(vp, cert.paving.variables, cert.paving.instances, xname, yname)
        failing = [c["id"] for c in indep if c["verdict"] != "everywhere"]
        title = (f"{base.name}: {len(cert.paving.instances)} conditions depending on {xname}, {yname}"
                 + (f"; held {', '.join(held)}" if held else "")
                 + (f"\n{len(failing)} conditions independent of the plane fail: {', '.join(failing[:3])}"
                    + (f" and {len(failing) - 3} more" if len(failing) > 3 else "") if failing else ""))
        paving_report.write_paving_csv(tmp / "paving.csv", cert.paving)
        certificate.write(tmp / "certificate.json", cert, scenario=base.name, vp=vp, variants=variants)
        fig = paving_report.paving_figure(cert.paving, xname, yname, curves, title)
        fig.savefig(tmp / "paving.png", dpi=120)
        summary = {"kind": "paving", "scenario": base.name, **cert.summary(), "independent_conditions": indep}
        atomic_write_text(tmp / "summary.json", dumps(summary, indent=2) + "\n")
    n = cert.paving.counts()
    print(f"{sum(n.values())} boxes: {n['inside']} inside, {n['outside']} outside, {n['boundary']} boundary "
          f"(resolution {cert.paving.resolution:g}); wrote {args.out}/paving.csv, paving.png, certificate.json")
    return 0
