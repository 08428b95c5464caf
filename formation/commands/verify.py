"""``formation verify``: check that a saved run is a solution of its declaration.

``TARGET`` is a run folder (written by ``formation simulate``) or a
``trace.npz`` file. The system is rebuilt from the trace's record as
``formation simulate`` builds it (``FormationModel(record)`` and
``supervisor.build_system``) and the trace is checked by
:func:`hybrid.check_solution`, independently of the engine that produced it.

Exit status: 0 when the trace is a solution, 1 when it is not, 2 for
unusable input (a missing or unreadable file, not a trace, a record the
model refuses).
"""

from __future__ import annotations

import argparse

import formation_model
from formation_model.simulation import SOLUTION_FACTOR

from .. import common

__all__ = ["NAME", "register", "run"]

NAME = "verify"
#: Segments and violations listed in the text output.
SHOWN = 5


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``formation verify``."""
    p = subparsers.add_parser(NAME, help="check that a saved trace is a solution of its declaration",
                              description="Re-derive every sample of a run folder or trace.npz from the "
                                          "model (re-integration of each segment, side, guard, reset and "
                                          "zero-order-hold rules of hybrid.check_solution); exit 1 if the "
                                          "trace is not a solution.")
    p.add_argument("target", metavar="TARGET", help="a run folder or a trace.npz file")
    p.add_argument("--factor", type=float, default=SOLUTION_FACTOR, metavar="F",
                   help="continuous traces: largest residual accepted, in units of the trace's "
                        f"atol + rtol |x| (default {SOLUTION_FACTOR:g}, the bound campaigns count runs by)")
    common.add_json_option(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Check ``args.target``; 1 when it is not a solution."""
    if not (args.factor > 0 and args.factor < float("inf")):
        raise common.UsageError(f"--factor: {args.factor!r}: must be a finite number > 0")
    trace = common.load_trace(args.target)
    check = formation_model.verify_trace(trace, factor=args.factor)
    if args.json:
        common.print_json(check.to_dict())
    else:
        _print(args.target, trace, check)
    return 0 if check.ok else 1


def _print(target, trace, check) -> None:
    unit = "(atol + rtol |x|)" if check.semantics == "continuous" else "zoh_tol (1 + |x|)"
    print(f"trace: {target}: {check.semantics}, status {trace.status}, {check.n_samples} samples, "
          f"{len(trace.events)} events")
    print(f"segments: {check.n_segments} checked; worst residual {check.worst_residual:.3g} {unit}, "
          f"bound {check.factor:g}")
    for s in check.worst_segments(SHOWN):
        if s.worst_residual <= 0.0:
            break
        where = f"x[{s.component}]" + (f" ({s.agent})" if s.agent else "")
        slide = f", sliding {', '.join(s.sliding)}" if s.sliding else ""
        print(f"  t=[{s.start:.6g}, {s.end:.6g}] j={s.j} ({s.cause}{slide}): worst {s.worst_residual:.3g} "
              f"at t={s.worst_t:.6g} {where}")
    counts = ", ".join(f"{n} {k}" for k, n in check.counts.items() if n) or "none"
    print(f"violations: {counts}")
    for v in check.violations[:SHOWN]:
        print(f"  {v.kind} t={v.t:.9g}" + (f" {v.agent}" if v.agent else "") + f": {v.detail}")
    print(f"verdict: {'solution' if check.ok else 'not a solution'}")
