"""``formation zeno``: switch counts, dwell times and the Zeno verdict of a run.

``TARGET`` is a run folder (written by ``formation simulate``), a
``trace.npz`` file, or a scenario (``paper`` or a TOML file) simulated now.
Options that shape a simulation (``--set``, ``--semantics``, ``--duration``,
``--seed``, ``--max-trace-mb``, ``--progress``) apply only to a scenario and
are refused (exit 2) with a trace.

Exit status: 0 when no follower is Zeno or chattering, 1 when one is, 2 for
unusable input.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from formation_model.simulation import simulate_scenario

from .. import common

__all__ = ["NAME", "register", "run", "zeno_document", "is_trace_target"]

NAME = "zeno"
#: Options that only a scenario target uses, with their "not given" value.
_SCENARIO_ONLY = {"set": [], "semantics": None, "duration": None, "seed": None,
                  "max_trace_mb": common.MAX_TRACE_MB, "progress": None}


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``formation zeno``."""
    p = subparsers.add_parser(NAME, help="switch counts, dwell times and the Zeno verdict",
                              description="Judge the switching of a run folder, a trace.npz file, or a fresh "
                                          "simulation of SCENARIO; exit 1 if a follower is Zeno or chattering.")
    p.add_argument("target", metavar="TARGET", help="a run folder, a trace.npz file, 'paper' or a TOML file")
    common.add_json_option(p)
    common.add_scenario_options(p)
    common.add_budget_option(p)
    common.add_progress_option(p)
    return p


def is_trace_target(target: str) -> bool:
    """A folder or a ``.npz`` path is a trace; anything else is a scenario."""
    path = Path(target)
    return path.is_dir() or path.suffix == ".npz"


def zeno_document(trace) -> dict:
    """The switching document of a trace (:func:`reports.build.switching_document`)
    with the run's ``run_status`` and ``run_message``."""
    from reports.build import supervisor_automaton, switching_document

    rep = switching_document(trace, supervisor_automaton(trace.params))
    rep["run_status"] = trace.status
    rep["run_message"] = trace.message
    return rep


def _trace_of(args):
    if is_trace_target(args.target):
        given = [name for name, unset in _SCENARIO_ONLY.items() if getattr(args, name) != unset]
        if given:
            flags = ", ".join("--" + name.replace("_", "-") for name in given)
            raise common.UsageError(f"{flags}: only apply when TARGET is a scenario; {args.target!r} is a trace")
        return common.load_trace(args.target)
    sc = common.load_scenario(args, args.target)
    est = common.check_budget(sc, args.max_trace_mb)
    return simulate_scenario(sc, progress=common.wants_progress(est, args))


def run(args: argparse.Namespace) -> int:
    """Judge the switching of ``args.target``; 1 when a follower is Zeno or chattering."""
    doc = zeno_document(_trace_of(args))
    if args.json:
        common.print_json(doc)
    else:
        _print_tables(doc)
    bad = any(a["verdict"] in ("zeno", "chattering") for a in doc["agents"].values())
    return 1 if bad else 0


def _print_tables(doc: dict) -> None:
    from reports.content import fmt

    print(f"run status: {doc['run_status']} ({doc['run_message']})")
    print(f"overall verdict: {doc['verdict']}; accumulation time: {fmt(doc['accumulation_time'])} s; "
          f"chattering dwell threshold {fmt(doc['dwell'])} s")
    print(f"{'follower':<14}{'verdict':<12}{'switches':>9}{'min dwell [s]':>15}{'median dwell [s]':>18}"
          "  per edge")
    for agent, a in doc["agents"].items():
        print(f"{agent:<14}{a['verdict']:<12}{a['switches']:>9}{fmt(a['dwell_min']):>15}"
              f"{fmt(a['dwell_median']):>18}  {fmt(a['per_edge'])}")
        if a.get("chattering_edges"):
            print(f"{'':<14}chattering edges: {fmt(a['chattering_edges'])}")
    cands = doc["candidates"]
    print("static Zeno candidates of the supervisor graph: " + ("none" if not cands else ""))
    for c in cands:
        print(f"  {' -> '.join(c['cycle'])}: {c['reason']}")
