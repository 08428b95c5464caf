"""``formation simulate``: run a scenario, write ``trace.npz`` and ``summary.json``."""

from __future__ import annotations

import argparse

from formation_model.simulation import simulate_scenario, summary
from hybrid.jsonio import dumps

from .. import common

__all__ = ["NAME", "register", "run", "KIND"]

NAME = "simulate"
#: Kind recorded in the output folder's marker (:data:`hybrid.atomic.MARKER`).
KIND = "simulate"


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``formation simulate``."""
    p = subparsers.add_parser(NAME, help="simulate a scenario and write trace.npz and summary.json",
                              description="Simulate SCENARIO ('paper' or a TOML file); write DIR/trace.npz "
                                          "(a hybrid.Trace) and DIR/summary.json. Exit 1 if the run does "
                                          "not finish.")
    common.add_scenario_argument(p)
    common.add_scenario_options(p)
    common.add_output_options(p)
    common.add_budget_option(p)
    common.add_progress_option(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Simulate ``args.scenario`` into ``args.out``; 0 when the run finished, else 1."""
    sc = common.load_scenario(args)
    est = common.check_budget(sc, args.max_trace_mb)
    with common.output_dir(args, KIND) as tmp:
        trace = simulate_scenario(sc, progress=common.wants_progress(est, args))
        doc = summary(trace)
        trace.save(tmp / "trace.npz")
        (tmp / "summary.json").write_text(dumps(doc, indent=2) + "\n", encoding="utf-8")
    print(human_summary(doc, args.out))
    return 0 if trace.status == "finished" else 1


def human_summary(doc: dict, out) -> str:
    """The lines ``formation simulate`` prints about a ``summary.json`` document."""
    lines = [f"{doc['scenario']}: {doc['status']} ({doc['message']}), {doc['semantics']['name']} semantics, "
             f"{doc['wall_time_s']:.3g} s wall, {doc['rhs_evaluations']} RHS evaluations"]
    for lab, n in doc["switches"].items():
        tim = ", ".join(f"{m} {s:.1f} s" for m, s in doc["time_in_mode"][lab].items())
        lines.append(f"  {lab}: {n} switches, ends in {doc['final_modes'][lab]} ({tim})")
    obs = doc["min_obstacle_distance"]
    lines.append(f"  min separation {doc['min_separation']:.3f} m"
                 + ("" if obs is None else f", min obstacle distance {obs:.3f} m"))
    lines.append(f"  wrote {out}/trace.npz and {out}/summary.json")
    return "\n".join(lines)
