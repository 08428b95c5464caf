"""The ``formation`` command line (DESIGN.md section 6).

::

    formation simulate SCENARIO [--semantics continuous|sampled] [--duration T] [--seed S]
                                [--set NAME=VALUE ...] --out DIR
    formation check    SCENARIO [--set NAME=VALUE ...] [--json]
    formation report   SCENARIO [--semantics ...] [--set NAME=VALUE ...] [--trace DIR] --out DIR
    formation zeno     DIR|SCENARIO [--json] [--semantics ...] [--set NAME=VALUE ...]

``SCENARIO`` is ``paper`` or a TOML file. Bad input is refused before any
work with a message naming the field, the value and the rule (exit status 2).
``check``, ``report`` and ``zeno`` are implemented by :mod:`proofs.cli` and
:mod:`reports.cli`, imported only when used.
"""

import argparse
import json
import sys
from pathlib import Path

from hybrid.atomic import atomic_write_text

from . import scenario as scenario_mod
from .scenario import ScenarioError

__all__ = ["main", "build_parser", "load_scenario"]


def _overrides(args):
    out = {}
    for text in getattr(args, "set", None) or []:
        name, value = scenario_mod.parse_override(text)
        out[name] = value
    for name in ("duration", "seed", "semantics"):
        value = getattr(args, name, None)
        if value is not None:
            out[name] = value
    return out


def load_scenario(args):
    """Load ``args.scenario`` with the command's ``--set``, ``--duration``,
    ``--seed`` and ``--semantics`` applied (raises `ScenarioError`)."""
    return scenario_mod.load(args.scenario, overrides=_overrides(args))


def _add_common(p, semantics=True):
    if semantics:
        p.add_argument("--semantics", choices=("continuous", "sampled"), default=None,
                       help="execution semantics (default: the scenario's)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE", default=[],
                   help="override a parameter, variant (denominator=corrected) or solver option "
                        "(solver.rtol=1e-7); repeatable")


def build_parser():
    """The argparse parser of ``formation``."""
    parser = argparse.ArgumentParser(
        prog="formation",
        description="Model, simulate and verify the supervisory leader-follower controller of "
                    "Guerra, Efimov, Zheng, Perruquetti (IFAC MICNON 2015).")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("simulate", help="simulate a scenario and write trace.npz and summary.json",
                       description="Simulate SCENARIO ('paper' or a TOML file); write DIR/trace.npz "
                                   "(a hybrid.Trace) and DIR/summary.json.")
    p.add_argument("scenario", metavar="SCENARIO", help="'paper' or a path to a TOML file")
    _add_common(p)
    p.add_argument("--duration", type=float, default=None, metavar="T", help="simulated time, s")
    p.add_argument("--seed", type=int, default=None, metavar="S", help="seed of the disturbances")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.set_defaults(handler=_simulate)

    p = sub.add_parser("check", help="admissibility conditions and derived bounds",
                       description="Check SCENARIO against the paper's conditions; exit 1 if one fails.")
    p.add_argument("scenario", metavar="SCENARIO", help="'paper' or a path to a TOML file")
    _add_common(p, semantics=False)
    p.add_argument("--json", action="store_true", help="print the JSON document")
    p.set_defaults(handler=_check)

    p = sub.add_parser("report", help="bound-versus-trace report (HTML, Markdown, verdicts.json)",
                       description="Simulate SCENARIO (or reuse --trace DIR) and write a report to DIR.")
    p.add_argument("scenario", metavar="SCENARIO", help="'paper' or a path to a TOML file")
    _add_common(p)
    p.add_argument("--trace", metavar="DIR", default=None,
                   help="reuse DIR/trace.npz written by 'formation simulate'")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.set_defaults(handler=_report)

    p = sub.add_parser("zeno", help="switch counts, dwell times and the Zeno verdict",
                       description="Judge the switching of a trace directory or of a fresh "
                                   "simulation of SCENARIO.")
    p.add_argument("target", metavar="TARGET", help="a directory with trace.npz, 'paper' or a TOML file")
    p.add_argument("--json", action="store_true", help="print the JSON document")
    _add_common(p)
    p.set_defaults(handler=_zeno)
    return parser


def _simulate(args):
    from .simulation import simulate_scenario, summary

    sc = load_scenario(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # A progress bar only where a run lasts more than a couple of seconds:
    # continuous runs, and long or large sampled ones.
    progress = sc.semantics == "continuous" or sc.duration * sc.n_followers > 2000
    trace = simulate_scenario(sc, progress=progress)
    doc = summary(trace)
    trace.save(out / "trace.npz")  # hybrid.Trace.save is itself atomic (temp file + rename)
    atomic_write_text(out / "summary.json", json.dumps(doc, indent=2) + "\n")
    print(_human(doc, out))
    return 0 if trace.status == "finished" else 1


def _human(doc, out):
    lines = [f"{doc['scenario']}: {doc['status']} ({doc['message']}), {doc['semantics']['name']} semantics, "
             f"{doc['wall_time_s']:.3g} s wall, {doc['rhs_evaluations']} RHS evaluations"]
    for lab, n in doc["switches"].items():
        tim = ", ".join(f"{m} {s:.1f} s" for m, s in doc["time_in_mode"][lab].items())
        lines.append(f"  {lab}: {n} switches, ends in {doc['final_modes'][lab]} ({tim})")
    obs = doc["min_obstacle_distance"]
    lines.append(f"  min separation {doc['min_separation']:.3f} m"
                 + ("" if obs is None else f", min obstacle distance {obs:.3f} m"))
    lines.append(f"  wrote {out / 'trace.npz'} and {out / 'summary.json'}")
    return "\n".join(lines)


def _check(args):
    sc = load_scenario(args)
    from proofs.cli import check_command

    return check_command(sc.params, sc.variants, args.json)


def _report(args):
    load_scenario(args)
    from reports.cli import report_command

    return report_command(args)


def _zeno(args):
    if not (Path(args.target) / "trace.npz").exists():
        scenario_mod.load(args.target, overrides=_overrides(args))
    from reports.cli import zeno_command

    return zeno_command(args)


def main(argv=None):
    """Entry point of the ``formation`` console script.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status: 0 success, 1 a failed run or check, 2 bad input.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except ScenarioError as exc:
        print(f"formation {args.command}: error: {exc}", file=sys.stderr)
        return 2
