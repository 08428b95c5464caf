"""``formation falsify``: search the declared uncertainty for a run that breaks a requirement.

::

    formation falsify SCENARIO (--bound ID[:FOLLOWER] | --spec FORMULA) [--over SPEC ...]
                      [--optimizer random|de|cma] [--budget N] [--trials T] [--seed S]
                      [--semantics S] [--workers W | --scheduler ADDR] [--force] --out DIR

Writes ``DIR/falsification.json``, ``history.csv``, ``validation.csv``,
``falsifying.toml`` (the best run as a scenario: ``formation report
DIR/falsifying.toml`` replays it), ``report.md`` with
``figures/robustness.png`` (robustness against simulations, per trial), and
``falsifying/`` (the bound report of the best run). ``DIR`` appears whole at
the end; finished trials are kept meanwhile in the sibling ``DIR.partial/``
(one file per trial), so the same command resumes after Ctrl-C or ``kill``.

Exit status: 1 when a trial falsified the requirement, 0 when none did, 2
for bad input (formula, signal, bound id, search space, output folder), 130
interrupted (finished trials kept).
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from campaigns.execute import MAX_CAMPAIGN_RUNS, check_campaign_size

from .. import common

__all__ = ["NAME", "register", "run", "KIND", "partial_dir"]

NAME = "falsify"
#: Kind recorded in the output folder's marker (:data:`hybrid.atomic.MARKER`).
KIND = "falsify"
#: Default simulations per trial: ARCH-COMP's falsification budget is 300 to
#: 1 500; the benchmarks of issue 10 aim at falsifying within 300.
DEFAULT_BUDGET = 300
#: Default trials: ARCH-COMP reports the falsification rate over 10.
DEFAULT_TRIALS = 10


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``formation falsify``."""
    p = subparsers.add_parser(
        NAME, help="search perturbations for a run that violates a bound or an STL requirement",
        description="Minimise the robustness of a bound (--bound ID[:FOLLOWER], 0-based follower; the "
                    "minimum over followers without it) or of an STL formula (--spec, rtamt syntax, time "
                    "bounds in seconds; signals z1_i, eps_f_i, gamma_i, clearance_i, mode_i, t, ...) over "
                    "the search space of --over (poses=M, headings=A, NAME=LO:HI, disturbance=K). Exit 1 if "
                    "a run with negative robustness was found.")
    common.add_scenario_argument(p)
    common.add_scenario_options(p, seed=False)
    goal = p.add_mutually_exclusive_group(required=True)
    goal.add_argument("--bound", metavar="ID[:FOLLOWER]", help="a bound of the registry (reports.registry)")
    goal.add_argument("--spec", metavar="FORMULA", help="an STL formula, e.g. 'always(clearance_0 >= 0.3)'")
    p.add_argument("--over", action="append", default=[], metavar="SPEC",
                   help="search space: poses=M (m), headings=A (rad), NAME=LO:HI, disturbance=K; repeatable")
    p.add_argument("--optimizer", choices=("random", "de", "cma"), default="de",
                   help="uniform random search, differential evolution (scipy) or CMA-ES (cma); default de")
    p.add_argument("--budget", type=int, default=DEFAULT_BUDGET, metavar="N",
                   help=f"simulations per trial (default {DEFAULT_BUDGET})")
    p.add_argument("--trials", type=int, default=DEFAULT_TRIALS, metavar="T",
                   help=f"independent trials (default {DEFAULT_TRIALS})")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the search (trial t: "
                   "SeedSequence(S).spawn(T)[t]); the disturbance seed is the scenario's")
    p.add_argument("--yes", action="store_true",
                   help=f"allow more than {MAX_CAMPAIGN_RUNS} simulations (budget x trials; refused otherwise, "
                        "with an estimate)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="W",
                       help="1: in-process; W > 1: a Dask LocalCluster of W processes (default: one per core), "
                            "one trial per task")
    where.add_argument("--scheduler", metavar="ADDR", default=None, help="an existing Dask scheduler")
    common.add_output_options(p)
    common.add_progress_option(p)
    return p


def partial_dir(out) -> Path:
    """The sibling folder that keeps finished trials until ``out`` is written."""
    out = Path(out)
    return out.with_name(out.name + ".partial")


def run(args: argparse.Namespace) -> int:
    """Falsify into ``args.out``; 1 when falsified, 0 when not."""
    from campaigns.execute import SchedulerError
    from campaigns.falsify import FalsifyError, FalsifySpec, Problem, run_falsification
    from campaigns.store import Store
    from formation_model import scenario as scenario_mod

    sc = common.load_scenario(args)
    if args.workers is not None and args.workers < 1:
        raise FalsifyError("--workers", args.workers, "must be an integer >= 1")
    spec = FalsifySpec(scenario_mod.to_raw(sc), sc.semantics, tuple(args.over), args.bound, args.spec,
                       args.optimizer, args.budget, args.trials, args.seed)
    Problem(spec)  # every input checked before the output folder is touched
    check_campaign_size("--budget x --trials", spec.budget * spec.trials, sc, sc.semantics, args.yes)
    with common.output_dir(args, KIND) as tmp:
        store = Store(partial_dir(args.out), spec, force=args.force)  # StoreError: exit 2
        # A falsification lasts minutes: a bar whenever someone watches (a terminal), or on request.
        progress = common.campaign_progress(args)
        try:
            result = run_falsification(spec, store, workers=args.workers, scheduler=args.scheduler,
                                       progress=progress)
        except KeyboardInterrupt:
            print(f"formation falsify: finished trials are kept in {partial_dir(args.out)}/; the same "
                  "command resumes from them", file=sys.stderr)
            raise
        except SchedulerError as exc:
            # bad or lost --scheduler: the error of the campaign, not of the output folder
            raise common.UsageError(f"{exc} (in {partial_dir(args.out)}/)") from None
        doc = write_outputs(result, tmp)
    shutil.rmtree(partial_dir(args.out), ignore_errors=True)
    rate = doc["falsification_rate"]
    med = doc["median_simulations"]
    print(f"falsify {spec.optimizer}: {sum(t['falsified'] for t in doc['trials'])}/{len(doc['trials'])} trials "
          f"falsified ({rate:.0%})" + (f", median {med:g} simulations" if med is not None else "")
          + f"; best robustness {doc['best_robustness']:.6g}"
          + (f" (replayed: {doc['replay_robustness']:.6g})" if doc["replay_robustness"] is not None else ""))
    print(f"  wrote {args.out}/: falsification.json, history.csv, validation.csv, falsifying.toml, report.md, "
          "figures/, falsifying/")
    return 1 if doc["falsified"] else 0


def write_outputs(result, out):
    """Write every output file of a falsification into the folder ``out``.

    Returns
    -------
    dict
        The ``falsification.json`` document, with ``best_robustness`` and
        ``replay_robustness`` (the best run simulated again from
        ``falsifying.toml``: equal on the same machine).
    """
    import reports
    from campaigns import falsify as fz
    from formation_model import scenario as scenario_mod
    from hybrid.provenance import provenance
    from hybrid.jsonio import dumps

    out = Path(out)
    sc, best = fz.falsifying_scenario(result)
    (out / "falsifying.toml").write_text(scenario_mod.to_toml(sc), encoding="utf-8")
    replay = scenario_mod.load(out / "falsifying.toml")
    trace = fz.simulate_runs([replay], result.spec.semantics)[0]
    doc = fz.summarize(result, provenance())
    doc["best_robustness"] = best
    doc["replay_robustness"] = result.problem.objective.robustness(trace)
    (out / "falsification.json").write_text(dumps(doc, indent=2) + "\n", encoding="utf-8")
    (out / "history.csv").write_text(fz.history_csv(result), encoding="utf-8")
    (out / "validation.csv").write_text(fz.validation_csv(result), encoding="utf-8")
    figures = out / "figures"
    figures.mkdir()
    fz.robustness_figure(result).savefig(figures / "robustness.png", dpi=100)
    (out / "report.md").write_text(fz.report_markdown(result, doc), encoding="utf-8")
    reports.build_report(replay, trace, out / "falsifying", name="falsifying.toml", feasibility=False)
    return doc
