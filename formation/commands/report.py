"""``formation report``: a bound-versus-trace report folder (HTML, Markdown, verdicts.json).

With ``--ensemble N`` (default `DEFAULT_ENSEMBLE_RUNS` of the semantics; 0 turns it off)
the report opens with evidence: an ensemble of ``N`` perturbed runs of the
same scenario in the same semantics (:func:`campaigns.ensemble.run_ensemble`,
perturbations ``--perturb``, default `DEFAULT_PERTURB`), each verdict's
fraction of runs with its Clopper-Pearson interval, and the single trace's
verdict as one sample of it. The ensemble's own folder (``runs.csv``,
``summary.json``, its report) is ``DIR/ensemble/``.

Exit status: 0 when the report folder was written, whatever its verdicts
(they are in the report); 2 for unusable input (unknown scenario, invalid
``--set``, a ``--trace`` that is unreadable or was produced by another
scenario, an unusable ``--out``, a bad ``--ensemble``/``--perturb``, an
unreachable ``--scheduler``); 130 interrupted (nothing written).
"""

from __future__ import annotations

import argparse

from formation_model.simulation import simulate_scenario
from hybrid.jsonio import to_jsonable

from .. import common

__all__ = ["NAME", "register", "run", "KIND", "record_mismatch", "DEFAULT_ENSEMBLE_RUNS", "DEFAULT_PERTURB"]

NAME = "report"
#: Kind recorded in the output folder's marker (:data:`hybrid.atomic.MARKER`).
KIND = "report"
#: Runs of the evidence ensemble by default, per semantics: enough for the
#: report to decide (issue 19). A verdict that holds in all ``n`` runs has the
#: 95 % Clopper-Pearson interval ``[0.025**(1/n), 1]``, of width <= 0.1 from
#: ``n = 36`` (``ln 0.025 / ln 0.9 = 35.01``); sampled runs are cheap enough
#: for 1000 (width 0.0037). Four runs gave ``[0.40, 1]``, which decides
#: nothing. What the continuous default costs on 2 cores is in the README
#: ("Known limits"): perturbed continuous runs of ``paper`` take 4-17 s each.
DEFAULT_ENSEMBLE_RUNS = {"continuous": 36, "sampled": 1000}
#: Perturbations of the evidence ensemble by default: a disturbance seed per
#: run and initial positions uniform within +-0.1 m (campaigns.space specs).
DEFAULT_PERTURB = ("seed", "poses=0.1")


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``formation report``."""
    p = subparsers.add_parser(NAME, help="bound-versus-trace report (HTML, Markdown, verdicts.json)",
                              description="Simulate SCENARIO (or reuse --trace DIR) and write a report to DIR.")
    common.add_scenario_argument(p)
    common.add_scenario_options(p)
    p.add_argument("--trace", metavar="DIR", default=None,
                   help="reuse DIR/trace.npz (or a trace.npz file) written by 'formation simulate'")
    p.add_argument("--ensemble", type=int, default=None, metavar="N",
                   help="evidence: N perturbed runs in the report's semantics (default "
                        + ", ".join(f"{n} {sem}" for sem, n in DEFAULT_ENSEMBLE_RUNS.items()) + "; 0: none)")
    p.add_argument("--perturb", action="append", default=None, metavar="SPEC",
                   help="perturbation of the evidence runs: seed | poses=M | headings=A | NAME=LO:HI "
                        f"(repeatable; default: {' '.join(DEFAULT_PERTURB)})")
    p.add_argument("--check-rate", type=float, default=None, metavar="R",
                   help="fraction of the evidence runs whose trace is checked to be a solution of the model "
                        "(as formation ensemble: default 0.02 sampled, 0.1 continuous; 1 checks every run)")
    ex = p.add_mutually_exclusive_group()
    ex.add_argument("--workers", type=int, default=None, metavar="W",
                    help="evidence runs: 1 in this process, W > 1 a Dask LocalCluster (default: one per core)")
    ex.add_argument("--scheduler", default=None, metavar="ADDRESS", help="evidence runs on an existing Dask "
                                                                         "scheduler")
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
    import reports
    from campaigns.ensemble import run_ensemble
    from campaigns.execute import SchedulerError, check_campaign_size
    from reports.content import verdict_lines

    sc = common.load_scenario(args)
    est = common.check_budget(sc, args.max_trace_mb)
    progress = common.wants_progress(est, args)
    trace = _reused_trace(args, sc) if args.trace else None
    semantics = (trace.semantics or {}).get("name") if trace is not None else sc.semantics
    perturb = DEFAULT_PERTURB if args.perturb is None else tuple(args.perturb)
    runs = DEFAULT_ENSEMBLE_RUNS[semantics] if args.ensemble is None else args.ensemble
    if runs < 0:
        raise common.UsageError(f"--ensemble {runs}: must be an integer >= 0 (0: no evidence section)")
    if runs == 0 and (args.perturb is not None or args.workers is not None or args.scheduler is not None
                      or args.check_rate is not None):
        raise common.UsageError("--perturb, --check-rate, --workers, --scheduler: only apply with --ensemble N > 0")
    if runs:  # an ensemble of 10**9 runs is refused with its estimate, before the output folder
        check_campaign_size("--ensemble", runs, sc, semantics, remedy="formation ensemble --yes")
    with common.output_dir(args, KIND) as tmp:
        ensemble = None
        if runs:  # first: run_ensemble refuses bad --perturb/--workers before any run or simulation
            try:
                ensemble = run_ensemble(sc, runs=runs, out=tmp / "ensemble", semantics=semantics,
                                        perturb=perturb, workers=args.workers, scheduler=args.scheduler,
                                        check_rate=args.check_rate, progress=common.campaign_progress(args))
            except SchedulerError as exc:  # bad input, not an output failure (an OSError otherwise)
                raise common.UsageError(str(exc)) from None
        error = None
        if trace is None:
            try:
                trace = simulate_scenario(sc, progress=progress)
            except Exception as exc:  # noqa: BLE001 - the report says so (issue 5), exit stays 0
                error = f"{type(exc).__name__}: {exc}"
        doc = reports.build_report(sc, trace, tmp, name=str(args.scenario), error=error, progress=progress,
                                   ensemble=ensemble)
    print(f"report of {doc['scenario']} ({doc['semantics']}) written to {args.out}/: "
          "report.html, report.md, figures/, verdicts.json")
    for topic, text, ok in verdict_lines(doc):
        mark = {True: "ok  ", False: "FAIL", None: "-   "}[ok]
        print(f"  {mark} {topic}: {text}")
    if ensemble is not None:
        verdicts = ensemble["verdicts"]
        every = sum(v["fraction"] == 1 for v in verdicts)
        never = sum(v["fraction"] == 0 for v in verdicts)
        ne = sum(v["fraction"] is None for v in verdicts)
        print(f"  evidence over {ensemble['runs']} perturbed runs ({', '.join(perturb)}): of {len(verdicts)} "
              f"verdicts, {every} hold in every run where they applied, {never} in none, "
              f"{len(verdicts) - every - never - ne} in some, {ne} not evaluable (applied in no run) "
              f"(fractions and {ensemble['confidence']:g} intervals in the report; {args.out}/ensemble/)")
    return 0
