"""What the report says, independent of its format.

The HTML and Markdown writers render the same sections built here from the
``verdicts.json`` document, so every number a reader sees in either format
is the number in ``verdicts.json``, formatted by :func:`fmt`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from . import registry
from .matrix import count_text

__all__ = ["ReportFigure", "Table", "fmt", "verdict_lines", "tables", "evidence_table", "evidence_headlines",
           "trace_verdict", "LEAD_FIGURE"]

#: How many failing items a verdict line names before "and N more": the
#: summary must stay a few lines; the tables below list every item.
_LIST_AT_MOST = 3

#: Name of the figure that opens the report (the verdict matrix).
LEAD_FIGURE = "fig0_verdict_matrix"


@dataclass(frozen=True)
class ReportFigure:
    """One figure of the report.

    Attributes
    ----------
    name : str
        File stem, e.g. ``"fig2_distances"`` (Markdown writes ``figures/<name>.png``).
    title : str
        Heading shown above the figure.
    caption : str
        What the figure shows and how to read it.
    png : bytes
        The rendered image.
    lead : bool
        Shown at the top of the report (the verdict matrix) instead of
        with the paper's figures.
    """

    name: str
    title: str
    caption: str
    png: bytes
    lead: bool = False


@dataclass(frozen=True)
class Table:
    """A titled table: a header row, rows of already formatted cells, and a note."""

    title: str
    header: list[str]
    rows: list[list[str]]
    note: str = ""
    ok: list[bool | None] = field(default_factory=list)


def fmt(x) -> str:
    """Format a verdict value for a reader.

    ``None`` becomes ``-``, booleans ``yes``/``no``, floats six significant
    digits (enough to compare with ``verdicts.json`` to ``1e-5`` relative),
    lists element-wise.
    """
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.6g}"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(fmt(v) for v in x) + "]"
    if isinstance(x, dict):
        return ", ".join(f"{k}={fmt(v)}" for k, v in x.items())
    return str(x)


def _holds_word(h) -> str:
    return {True: "holds", False: "VIOLATED", None: "not applicable"}[h]


def _some(items: list[str]) -> str:
    shown = "; ".join(items[:_LIST_AT_MOST])
    more = len(items) - _LIST_AT_MOST
    return shown + (f"; and {more} more (see the tables)" if more > 0 else "")


def verdict_lines(doc: dict) -> list[tuple[str, str, bool | None]]:
    """The verdict section on top of the report.

    Parameters
    ----------
    doc : dict
        The ``verdicts.json`` document.

    Returns
    -------
    list of (str, str, bool or None)
        ``(topic, sentence, ok)``; ``ok`` colours the line (``None``:
        neutral).
    """
    lines = []
    finished = doc["status"] == "finished"
    no_trace = doc["status"] == "simulation_error"
    msg = doc.get("message", "")
    if finished:
        tail = ""
    elif no_trace:
        tail = " - the simulation produced no trace; only the parameter-level verdicts below are available"
    else:
        tail = " - the run ended early; bounds are checked on the part that was simulated"
    lines.append(("Run", f"status {doc['status']}" + (f": {msg}" if msg else "") + tail, finished))
    conds = doc["admissibility"]
    bad = [c for c in conds if not c["holds"]]
    if not conds:
        lines.append(("Admissibility", "not evaluated", None))
    elif bad:
        lines.append(("Admissibility", f"NOT admissible: {len(bad)} of {len(conds)} conditions fail: "
                      + _some([f"{c['id']} ({c['equation']}, margin {fmt(c['margin'])})" for c in bad]), False))
    else:
        lines.append(("Admissibility", f"admissible: all {len(conds)} conditions hold", True))
    feas = doc.get("feasibility")
    if feas is not None:
        if feas.get("feasible"):
            lines.append(("Joint feasibility", "all conditions can hold at once, e.g. with "
                          + fmt(feas.get("example") or {}), True))
        else:
            groups = ["{" + ", ".join(c.get("conditions", [])) + "}" + f" ({c.get('kind', '')})"
                      for c in feas.get("contradictions", [])]
            lines.append(("Joint feasibility", "no parameter set satisfying all conditions was found"
                          + (": conflicting groups " + _some(groups) if groups else "")
                          + (f" [{feas['method']}]" if feas.get("method") else ""), False))
    lem = doc["lemmas"]
    badl = [x for x in lem if not x["holds"]]
    if lem:
        lines.append(("Lemmas", f"{len(lem) - len(badl)} of {len(lem)} hold"
                      + (": fails " + _some([f"{x['id']} ({x['equation']})" for x in badl]) if badl else ""),
                      not badl))
    if no_trace:
        lines.append(("Bounds", "not checked: no trace", None))
        lines.append(("Zeno", "not analysed: no trace", None))
        return lines
    bounds = doc["bounds"]
    nv = [b for b in bounds if b["holds"] is False]
    nh = sum(b["holds"] is True for b in bounds)
    nn = sum(b["holds"] is None for b in bounds)
    text = f"{nh} hold, {len(nv)} violated, {nn} not applicable"
    # A parameter inequality is violated "from t = 0" by construction; the
    # reader wants the first thing that went wrong in the simulation.
    on_trace = [b for b in nv if b.get("kind", "trace") != "parameter" and b["first_violation_t"] is not None]
    if on_trace:
        first = min(on_trace, key=lambda b: b["first_violation_t"])
        text += (f"; earliest violation on the trace: {first['id']} ({first['equation']}) for "
                 f"{first['robot'] or 'the group'} at t = {fmt(first['first_violation_t'])} s")
    par = sorted({b["id"] for b in nv if b.get("kind") == "parameter"})
    if par:
        text += "; violated by the parameters: " + ", ".join(par)
    lines.append(("Bounds", text, not nv))
    z = doc["zeno"]
    verdicts = {a: v.get("verdict", "none") for a, v in z.get("agents", {}).items()}
    worst = [a for a, v in verdicts.items() if v in ("zeno", "chattering")]
    ztext = ", ".join(f"{a}: {v}" for a, v in verdicts.items()) or "no follower"
    if z.get("accumulation_time") is not None:
        ztext += f"; accumulation time {fmt(z['accumulation_time'])} s"
    lines.append(("Zeno", ztext, not worst))
    return lines


def tables(doc: dict) -> list[Table]:
    """The detail tables, in report order.

    Parameters
    ----------
    doc : dict
        The ``verdicts.json`` document.

    Returns
    -------
    list of Table
        Evidence over the ensemble (when there is one), bounds, the bound
        registry, derived quantities, admissibility, lemmas, switching.
    """
    out = []
    ev = evidence_table(doc)
    if ev is not None:
        out.append(ev)
    b_rows = [[b["id"], b["equation"], b["robot"] or "all", _holds_word(b["holds"]), fmt(b["margin"]),
               fmt(b["first_violation_t"]), fmt(b["applies_from"]), fmt(b["applies_to"]), b.get("detail", "")]
              for b in doc["bounds"]]
    out.append(Table("Bounds against the trace",
                     ["id", "equation", "robot", "verdict", "margin", "first violation t [s]",
                      "applies from [s]", "applies to [s]", "detail"],
                     b_rows,
                     "margin = bound - value at the worst checked sample (unit of the signal; seconds for "
                     "deadlines); positive means the bound holds, and a negative margin smaller than the "
                     "tolerance of the semantics (solver and event location in continuous time, the "
                     "eps_f = 0 tolerance in sampled time) still holds. Each bound is checked only where it "
                     "applies, jump instants included.",
                     [b["holds"] for b in doc["bounds"]]))
    out.append(Table("The bounds checked (reports.registry)",
                     ["id", "equation", "applies", "signal", "bound", "units", "meaning"],
                     [[b.id, b.equation, b.applies, b.signal, b.bound, b.units, b.meaning]
                      for b in registry.BOUNDS],
                     "applies: each visit to that supervisor mode from its activation, the whole run, or the "
                     "parameters. The robustness of a bound is its margin (negative = violated; +inf where it "
                     "never applies)."))
    derived = doc.get("derived", {})
    if derived:
        out.append(Table("Derived quantities", ["quantity", "value"],
                         [[k, fmt(v)] for k, v in derived.items()]))
    out.append(Table("Admissibility conditions",
                     ["id", "equation", "meaning", "value", "bound", "margin", "holds", "detail"],
                     [[c["id"], c["equation"], c.get("meaning", ""), fmt(c.get("value")), fmt(c.get("bound")),
                       fmt(c["margin"]), fmt(c["holds"]), c.get("detail", "")] for c in doc["admissibility"]],
                     "margin is the signed distance to the boundary of the condition; positive means it holds.",
                     [c["holds"] for c in doc["admissibility"]]))
    out.append(Table("Lemma inequalities",
                     ["id", "equation", "claim", "holds", "counterexample", "violation", "argument"],
                     [[x["id"], x["equation"], str(x.get("claim") or ""), fmt(x["holds"]),
                       fmt(x.get("counterexample")), fmt(x.get("violation")), str(x.get("argument") or "")]
                      for x in doc["lemmas"]],
                     "each inequality is checked for every disturbance in [d_min, d_max] and every estimation "
                     "error within eta_bar; a failure comes with a counterexample and the amount of violation.",
                     ok=[x["holds"] for x in doc["lemmas"]]))
    z = doc["zeno"]
    z_rows = [[a, v.get("verdict", ""), fmt(v.get("switches")), fmt(v.get("dwell_min")),
               fmt(v.get("dwell_median")), fmt(v.get("accumulation_time")),
               fmt(v.get("per_edge", {}))] for a, v in z.get("agents", {}).items()]
    cand = z.get("candidates", [])
    note = ("static Zeno candidates of the automaton graph: "
            + ("; ".join(f"{' -> '.join(c['cycle'])} ({c['reason']})" for c in cand) if cand else "none"))
    out.append(Table("Switching and Zeno analysis",
                     ["follower", "verdict", "switches", "min dwell [s]", "median dwell [s]",
                      "accumulation time [s]", "per edge"], z_rows, note,
                     [v.get("verdict") not in ("zeno", "chattering") for v in z.get("agents", {}).values()]))
    return out


def trace_verdict(doc: dict, verdict_id: str, robot: str | None) -> bool | None | str:
    """The single trace's value of a campaign verdict, if the report knows it.

    Parameters
    ----------
    doc : dict
        The ``verdicts.json`` document.
    verdict_id, robot : str, str or None
        As in the campaign contract (``robot`` None for run-wide verdicts).

    Returns
    -------
    bool, None or str
        ``holds`` of the bound for a registered bound id (``None``: not
        applicable), ``status == "finished"`` for ``finished``, minimum
        clearance (to robots and obstacles) > 0 for ``no_contact``, Zeno verdict ``none`` for
        ``zeno_none``, final mode ``following`` for ``final_following``; the
        string ``"unknown"`` for any other verdict.
    """
    if verdict_id == "finished" and robot is None:
        return doc["status"] == "finished"
    summary = doc.get("summary") or {}
    # the campaign definitions of campaigns.stats.verdicts_of, read off this trace
    if verdict_id == "no_contact" and robot is None and summary.get("min_clearance") is not None:
        return summary["min_clearance"] > 0
    if verdict_id == "zeno_none" and robot in doc["zeno"]["agents"]:
        return doc["zeno"]["agents"][robot]["verdict"] == "none"
    if verdict_id == "final_following" and robot in summary.get("final_modes", {}):
        return summary["final_modes"][robot] == "following"
    for b in doc.get("bounds", []):
        if b["id"] == verdict_id and b["robot"] == robot:
            return b["holds"]
    return "unknown"


def evidence_table(doc: dict) -> Table | None:
    """Each campaign verdict over the ensemble's runs, with this trace as one sample.

    Parameters
    ----------
    doc : dict
        The ``verdicts.json`` document; its ``ensemble`` (``runs``,
        ``confidence``, ``verdicts``, ``stopping``) or ``None``.

    Returns
    -------
    Table or None
        ``None`` without an ensemble.  One row per verdict:
        holds/applicable (of runs), fraction, the interval at the ensemble's confidence, and the value on
        the trace of this report.
    """
    ens = doc.get("ensemble")
    if not ens:
        return None
    return _evidence(doc, ens["verdicts"], f"Evidence over {ens['runs']} runs, every verdict",
                     f"Fraction of the ensemble's runs where each verdict applied in which it holds, with its "
                     f"interval at confidence {fmt(ens['confidence'])} (n/e: it applied in no run, not "
                     f"evaluable); the last column is the trace of this report, one sample of that "
                     f"distribution.")


def evidence_headlines(doc: dict) -> Table | None:
    """The headline verdicts over the ensemble: per verdict id its worst robot.

    Parameters
    ----------
    doc : dict
        The ``verdicts.json`` document with its ``ensemble`` (or ``None``).

    Returns
    -------
    Table or None
        ``None`` without an ensemble.  One row per verdict id (order of
        appearance): the robot with the smallest fraction of holding runs
        (not-evaluable verdicts last), its holds/applicable (of runs), fraction, interval,
        and this trace's value for that robot.
    """
    ens = doc.get("ensemble")
    if not ens:
        return None
    worst: dict[str, dict] = {}
    for v in ens["verdicts"]:
        key = (v["fraction"] is None, v["fraction"] if v["fraction"] is not None else 0.0)
        if v["id"] not in worst or key < worst[v["id"]][0]:
            worst[v["id"]] = (key, v)
    stop = ens.get("stopping")
    return _evidence(doc, [w[1] for w in worst.values()], f"Evidence over {ens['runs']} runs",
                     f"Each verdict for its worst follower: the fraction of the runs where it applied (of "
                     f"{ens['runs']}) in which it holds and its interval at confidence "
                     f"{fmt(ens['confidence'])}; n/e: it applied in no run. 'this trace' is the run "
                     f"of this report, one sample of that distribution; the table 'every verdict' below has "
                     f"all followers." + (f" Stopping rule: {fmt(stop)}." if stop else ""))


def _evidence(doc: dict, verdicts, title: str, note: str) -> Table:
    word = {True: "holds", False: "VIOLATED", None: "not applicable", "unknown": "-"}
    rows, ok = [], []
    for v in verdicts:
        ci = v.get("ci")
        f = v.get("fraction")
        rows.append([v["id"], v["robot"] or "run", count_text(v), "n/e" if f is None else fmt(f),
                     "-" if ci is None else f"[{fmt(ci[0])}, {fmt(ci[1])}]",
                     word[trace_verdict(doc, v["id"], v["robot"])]])
        ok.append(None if f is None else (True if f == 1 else (False if f == 0 else None)))
    return Table(title, ["verdict", "robot", "holds/applicable (of runs)", "fraction",
                         f"{fmt(doc['ensemble']['confidence'])} interval", "this trace"], rows, note, ok)
