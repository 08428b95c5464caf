"""``build_report``: from a scenario and its trace to the report folder.

Steps: the admissibility conditions, derived quantities and lemma checks of
:mod:`proofs` (parameters only); the signals of the trace
(``formation_model.signals``); every bound of :mod:`reports.checks`; the
switching analysis of :mod:`hybrid`; the figures; then the files, each
written atomically: ``figures/*.png``, ``report.md``, ``report.html`` and
last ``verdicts.json`` (so a folder with a ``verdicts.json`` newer than its
other files holds a complete report).

A run that ended early (status ``zeno``, ``solver_failed`` ...) is reported
on the part that was simulated, with its status on top.  A simulation that
raised before producing any trace is reported with status
``simulation_error``, the error message, the parameter-level verdicts and no
trace-level bound.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import hybrid
import proofs
from hybrid.jsonio import to_jsonable
from hybrid.provenance import provenance

from . import matrix, registry
from .checks import summary_numbers, tolerances_for
from .html import write_html
from .markdown import write_markdown
from .verdicts import SCHEMA_VERSION, write_verdicts

__all__ = ["build_report", "validate_ensemble", "supervisor_automaton", "switching_document"]


def supervisor_automaton(params: dict):
    """The supervisor automaton of a run, rebuilt from its parameters.

    Parameters
    ----------
    params : dict
        The run record stored as ``trace.params`` by
        ``formation_model.simulate_scenario``.

    Returns
    -------
    hybrid.Automaton
    """
    from formation_model.model import FormationModel
    from formation_model.supervisor import build_automaton

    return build_automaton(FormationModel(params))


def switching_document(trace, automaton) -> dict:
    """The ``zeno`` section: ``hybrid.analyze_switching`` of the trace and the
    static Zeno candidates of the supervisor automaton, in JSON types.

    Parameters
    ----------
    trace : hybrid.Trace
    automaton : hybrid.Automaton
        From :func:`supervisor_automaton`.

    Returns
    -------
    dict
    """
    doc = to_jsonable(hybrid.analyze_switching(trace).to_dict())
    doc["candidates"] = to_jsonable(hybrid.zeno_candidates(automaton))
    return doc


def _condition(c) -> dict:
    d = to_jsonable(c)
    d["holds"] = bool(d.get("holds"))
    for key in ("id", "equation", "meaning", "detail"):
        d[key] = "" if d.get(key) is None else str(d[key])
    return d


def _lemma(x) -> dict:
    d = to_jsonable(x)
    d["holds"] = bool(d.get("holds"))
    for key in ("id", "equation"):
        d[key] = str(d.get(key, ""))
    return d


def _scenario_name(scenario, name: str | None) -> str:
    if name is not None:
        return str(name)
    return str(getattr(scenario, "name", None) or getattr(scenario, "source", None) or "scenario")


def validate_ensemble(ensemble) -> dict | None:
    """Check the ``ensemble`` argument of :func:`build_report` before any work.

    Parameters
    ----------
    ensemble : dict or None
        ``{"runs": int >= 1, "confidence": float in (0, 1), "verdicts": list,
        "stopping": object}``; ``verdicts`` follows the campaign
        ``summary.json`` contract (:mod:`reports.matrix`), each with
        ``runs`` at most the ensemble's.

    Returns
    -------
    dict or None
        The ensemble in JSON types.

    Raises
    ------
    ValueError
        Naming the field, its value and the rule.
    """
    if ensemble is None:
        return None
    if not isinstance(ensemble, dict):
        raise ValueError(f"ensemble: {type(ensemble).__name__} is not a dict with runs, confidence, verdicts, "
                         "stopping")
    missing = [k for k in ("runs", "confidence", "verdicts", "stopping") if k not in ensemble]
    if missing:
        raise ValueError(f"ensemble: missing key(s) {', '.join(missing)}")
    runs, conf = ensemble["runs"], ensemble["confidence"]
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ValueError(f"ensemble.runs: {runs!r} is not an integer >= 1")
    if isinstance(conf, bool) or not isinstance(conf, (int, float)) or not 0 < conf < 1:
        raise ValueError(f"ensemble.confidence: {conf!r} is not a number in (0, 1)")
    if not isinstance(ensemble["verdicts"], list):
        raise ValueError(f"ensemble.verdicts: {type(ensemble['verdicts']).__name__} is not a list")
    matrix.verdict_matrix_data(ensemble["verdicts"])  # the contract's keys and 0 <= holds <= runs
    for k, v in enumerate(ensemble["verdicts"]):
        if int(v["runs"]) > runs:
            raise ValueError(f"ensemble.verdicts[{k}].runs: {v['runs']} exceeds ensemble.runs = {runs}")
    return to_jsonable(ensemble)


def build_report(scenario, trace, out_dir, *, name: str | None = None, semantics: str | None = None,
                 error: str | None = None, feasibility: bool = True, progress: bool = False,
                 ensemble: dict | None = None) -> dict:
    """Check a trace against the paper's bounds and write the report folder.

    Parameters
    ----------
    scenario : formation_model.scenario.Scenario
        The scenario (``params``, ``variants``, ``obstacles``...).
    trace : hybrid.Trace or None
        Its simulation; ``None`` when the simulation raised, with the
        message in ``error``.
    out_dir : str or pathlib.Path
        Report folder, created if missing.
    name : str, optional
        Scenario name shown in the report (default: the scenario's own).
    semantics : str, optional
        ``"continuous"`` or ``"sampled"``; default: that of the trace, else
        of the scenario.
    error : str, optional
        Why there is no trace.
    feasibility : bool, optional
        Include the joint-feasibility search of ``proofs.check`` (whether
        all admissibility conditions can hold at once for the scenario's
        free parameters; takes seconds).
    progress : bool, optional
        Show a progress bar over the steps (on stderr).
    ensemble : dict, optional
        Evidence from a campaign over perturbed runs of the scenario:
        ``runs``, ``confidence``, ``verdicts`` (the campaign ``summary.json``
        contract: ``{"id", "robot", "holds", "runs", "fraction", "ci"}``),
        ``stopping``.  The report then opens with an evidence section (the
        verdict matrix over the runs, each verdict's fraction and interval,
        this trace's value as one sample); stored as ``ensemble`` in
        ``verdicts.json`` (``null`` without).

    Returns
    -------
    dict
        The ``verdicts.json`` document that was written.

    References
    ----------
    Guerra et al. 2015: eq. 11, 15, 17, 20, Lemma 2, section 3.4 and
    Conjecture 5 for the bounds (see :mod:`reports.checks`).
    """
    from tqdm import tqdm

    ensemble = validate_ensemble(ensemble)
    out_dir = Path(out_dir)
    steps = tqdm(total=5, desc="report", unit="step", disable=not progress, leave=False)
    params, variants = scenario.params, scenario.variants
    res = proofs.check(params, variants, feasibility=feasibility)
    derived = to_jsonable(res.derived)
    steps.update()
    if semantics is None:
        semantics = (trace.semantics or {}).get("name") if trace is not None else None
        semantics = semantics or getattr(scenario, "semantics", "continuous")
    automaton = supervisor_automaton(trace.params) if trace is not None else None
    doc = {
        "schema_version": SCHEMA_VERSION,
        "scenario": _scenario_name(scenario, name),
        "semantics": semantics,
        "variants": to_jsonable(dict(variants)),
        "status": trace.status if trace is not None else "simulation_error",
        "message": (trace.message if trace is not None else (error or "the simulation produced no trace")),
        "admissible": None,
        "admissibility": [_condition(c) for c in res.conditions],
        "lemmas": [_lemma(x) for x in res.lemmas],
        "derived": derived,
        "bounds": [],
        "zeno": {"accumulation_time": None, "agents": {}, "candidates": []},
        "ensemble": ensemble,
        "provenance": to_jsonable(provenance()),
    }
    doc["admissible"] = all(c["holds"] for c in doc["admissibility"]) if doc["admissibility"] else None
    if feasibility and getattr(res, "feasibility", None) is not None:
        doc["feasibility"] = to_jsonable(res.feasibility)
    figures = []
    if trace is not None and trace.t.size:
        from formation_model import signals

        sig = signals(trace, scenario)
        labels = list(trace.agents)
        obstacles = np.asarray(scenario.obstacles, float).reshape(-1, 2)
        steps.update()
        # The run record holds the parameters the trace was produced with.
        checks = registry.evaluate(trace.t, sig, labels, trace.params, res.derived,
                                   tolerances=tolerances_for(trace.semantics))
        doc["bounds"] = [c.result.to_dict() for c in checks]
        steps.update()
        doc["zeno"] = zeno = switching_document(trace, automaton)
        doc["summary"] = to_jsonable({
            "t_start": float(trace.t[0]), "t_end": float(trace.t[-1]), "samples": int(trace.t.size),
            "events": len(trace.events), **summary_numbers(trace.t, sig, obstacles),
            "final_modes": {lab: str(trace.mode_names(lab)[-1]) for lab in labels},
            # the campaigns' run-wide separation (campaigns.jobs.reduce_trace): robots and obstacles
            "min_clearance": float(np.min(sig["clearance"])) if np.size(sig["clearance"]) else None,
            "rhs_evaluations": trace.stats.get("nfev"), "wall_time_s": trace.stats.get("wall_time_s")})
        # Drawing loads matplotlib: only here, so that importing reports does not.
        from .figures import make_figures

        figures = make_figures(trace.t, sig, labels, "leader", trace.params, res.derived, obstacles, checks,
                               zeno, trace.events, automaton.graph)
    else:
        if automaton is not None:  # a trace without samples: the static analysis still applies
            doc["zeno"]["candidates"] = to_jsonable(hybrid.zeno_candidates(automaton))
        steps.update(2)
    from .figures import verdict_matrix_figure

    lead = verdict_matrix_figure(doc)
    figures = ([lead] if lead is not None else []) + figures
    steps.update()
    write_markdown(out_dir, doc, figures)
    write_html(out_dir / "report.html", doc, figures)
    write_verdicts(out_dir / "verdicts.json", doc)
    steps.update()
    steps.close()
    return doc
