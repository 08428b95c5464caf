"""The ``formation report`` and ``formation zeno`` subcommands.

``formation_model.cli`` owns the argument parser and imports this module
lazily (matplotlib is loaded only when a report is asked for); it calls
:func:`report_command` or :func:`zeno_command` with the parsed
:class:`argparse.Namespace`.

Exit status
-----------
``report``: 0 when the report folder was written (whatever the verdicts:
they are in the report), 2 for unusable input (unknown scenario, invalid
``--set``, a ``--trace`` that is unreadable or was produced by another
scenario).

``zeno``: 0 when no follower is Zeno or chattering, 1 when one is, 2 for
unusable input.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import hybrid

from .build import build_report, supervisor_automaton, switching_document, to_jsonable
from .content import fmt, verdict_lines

__all__ = ["report_command", "zeno_command", "load_trace"]


def _err(cmd: str, msg: str) -> int:
    print(f"formation {cmd}: error: {msg}", file=sys.stderr)
    return 2


def _load_scenario(source, semantics, sets):
    from formation_model.scenario import load, parse_override

    overrides = dict(parse_override(s) for s in (sets or []))
    if semantics:
        overrides["semantics"] = semantics
    return load(source, overrides)


def load_trace(path) -> hybrid.Trace:
    """Load ``path/trace.npz`` (``path`` a folder written by ``formation simulate``) or ``path`` itself.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    hybrid.Trace

    Raises
    ------
    FileNotFoundError, hybrid.TraceFormatError
    """
    path = Path(path)
    file = path / "trace.npz" if path.is_dir() else path
    if not file.exists():
        raise FileNotFoundError(f"{file} does not exist (expected a folder written by 'formation simulate')")
    return hybrid.Trace.load(file)


def _record_mismatch(expected: dict, stored: dict) -> list[str]:
    # Both sides through JSON types, so that a lossless round trip compares equal.
    a, b = to_jsonable(expected), to_jsonable(stored)
    return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))


def _simulate(sc):
    from formation_model import simulate_scenario

    try:
        return simulate_scenario(sc, semantics=sc.semantics), None
    except Exception as exc:  # noqa: BLE001 - reported in the report, see build_report
        # A crash of the model or the engine still yields a report that says
        # so (issue 5: a run that ends early produces a report); the CLI
        # exit status stays 0 because the report was written.
        return None, f"{type(exc).__name__}: {exc}"


def report_command(args) -> int:
    """Run ``formation report SCENARIO [--semantics S] [--set NAME=VALUE ...] [--trace DIR] --out DIR``.

    Parameters
    ----------
    args : argparse.Namespace
        ``scenario`` (``"paper"`` or a TOML path), ``semantics`` (or
        ``None``: the scenario's), ``set`` (list of ``"NAME=VALUE"`` or
        ``None``), ``trace`` (folder or ``.npz`` of a previous ``formation
        simulate``, or ``None`` to simulate now), ``out`` (report folder).

    Returns
    -------
    int
        Exit status (see module docstring).
    """
    from formation_model.scenario import ScenarioError

    try:
        sc = _load_scenario(args.scenario, args.semantics, args.set)
    except ScenarioError as exc:
        return _err("report", str(exc))
    error = None
    if args.trace:
        try:
            trace = load_trace(args.trace)
        except (OSError, hybrid.TraceFormatError) as exc:
            return _err("report", str(exc))
        differ = _record_mismatch(sc.record(), trace.params)
        if differ:
            return _err("report", f"--trace {args.trace} was not produced by this scenario: "
                                  f"{', '.join(differ)} differ")
        if args.semantics and (trace.semantics or {}).get("name") != args.semantics:
            return _err("report", f"--trace {args.trace} has semantics {(trace.semantics or {}).get('name')!r}, "
                                  f"not {args.semantics!r}")
    else:
        trace, error = _simulate(sc)
    doc = build_report(sc, trace, args.out, name=str(args.scenario), error=error, progress=sys.stderr.isatty())
    out = Path(args.out)
    print(f"report of {doc['scenario']} ({doc['semantics']}) written to {out}/: "
          "report.html, report.md, figures/, verdicts.json")
    for topic, text, ok in verdict_lines(doc):
        mark = {True: "ok  ", False: "FAIL", None: "-   "}[ok]
        print(f"  {mark} {topic}: {text}")
    return 0


def _zeno_document(trace) -> dict:
    rep = switching_document(trace, supervisor_automaton(trace.params))
    rep["run_status"] = trace.status
    rep["run_message"] = trace.message
    return rep


def zeno_command(args) -> int:
    """Run ``formation zeno DIR|SCENARIO [--json] [--semantics S] [--set NAME=VALUE ...]``.

    Parameters
    ----------
    args : argparse.Namespace
        ``target``: a folder holding ``trace.npz`` (or the ``.npz`` itself),
        or a scenario to simulate now; ``json`` (bool); ``semantics`` and
        ``set`` as for ``report`` (used only when a scenario is simulated).

    Returns
    -------
    int
        Exit status (see module docstring).
    """
    from formation_model.scenario import ScenarioError

    target = Path(args.target)
    if target.is_dir() or target.suffix == ".npz":
        try:
            trace = load_trace(target)
        except (OSError, hybrid.TraceFormatError) as exc:
            return _err("zeno", str(exc))
    else:
        try:
            sc = _load_scenario(args.target, args.semantics, args.set)
        except ScenarioError as exc:
            return _err("zeno", str(exc))
        trace, error = _simulate(sc)
        if trace is None:
            return _err("zeno", f"the simulation failed: {error}")
    doc = _zeno_document(trace)
    if args.json:
        print(json.dumps(doc, indent=2, allow_nan=False))
    else:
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
    bad = any(a["verdict"] in ("zeno", "chattering") for a in doc["agents"].values())
    return 1 if bad else 0
