"""``formation report``: a bound-versus-trace report folder (HTML, Markdown, verdicts.json).

Exit status: 0 when the report folder was written, whatever its verdicts
(they are in the report); 2 for unusable input (unknown scenario, invalid
``--set``, a ``--trace`` that is unreadable or was produced by another
scenario, an unusable ``--out``).
"""

from __future__ import annotations

import argparse

import reports
from formation_model.simulation import simulate_scenario
from hybrid.jsonio import to_jsonable
from reports.content import verdict_lines

from .. import common

__all__ = ["NAME", "register", "run", "KIND", "record_mismatch"]

NAME = "report"
#: Kind recorded in the output folder's marker (:data:`hybrid.atomic.MARKER`).
KIND = "report"


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``formation report``."""
    p = subparsers.add_parser(NAME, help="bound-versus-trace report (HTML, Markdown, verdicts.json)",
                              description="Simulate SCENARIO (or reuse --trace DIR) and write a report to DIR.")
    common.add_scenario_argument(p)
    common.add_scenario_options(p)
    p.add_argument("--trace", metavar="DIR", default=None,
                   help="reuse DIR/trace.npz (or a trace.npz file) written by 'formation simulate'")
    common.add_output_options(p)
    common.add_budget_option(p)
    common.add_progress_option(p)
    return p


def record_mismatch(expected: dict, stored: dict) -> list[str]:
    """Keys on which two run records differ, compared as JSON (so a lossless round trip is equal)."""
    a, b = to_jsonable(expected), to_jsonable(stored)
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def _reused_trace(args, sc):
    trace = common.load_trace(args.trace)
    differ = record_mismatch(sc.record(), trace.params)
    if differ:
        raise common.UsageError(f"--trace {args.trace} was not produced by this scenario: "
                                f"{', '.join(differ)} differ")
    stored = (trace.semantics or {}).get("name")
    if args.semantics and stored != args.semantics:
        raise common.UsageError(f"--trace {args.trace} has semantics {stored!r}, not {args.semantics!r}")
    return trace


def run(args: argparse.Namespace) -> int:
    """Write the report of ``args.scenario`` to ``args.out``; 0 once it is written."""
    sc = common.load_scenario(args)
    est = common.check_budget(sc, args.max_trace_mb)
    progress = common.wants_progress(est, args)
    trace = _reused_trace(args, sc) if args.trace else None
    with common.output_dir(args, KIND) as tmp:
        error = None
        if trace is None:
            try:
                trace = simulate_scenario(sc, progress=progress)
            except Exception as exc:  # noqa: BLE001 - the report says so (issue 5), exit stays 0
                error = f"{type(exc).__name__}: {exc}"
        doc = reports.build_report(sc, trace, tmp, name=str(args.scenario), error=error, progress=progress)
    print(f"report of {doc['scenario']} ({doc['semantics']}) written to {args.out}/: "
          "report.html, report.md, figures/, verdicts.json")
    for topic, text, ok in verdict_lines(doc):
        mark = {True: "ok  ", False: "FAIL", None: "-   "}[ok]
        print(f"  {mark} {topic}: {text}")
    return 0
