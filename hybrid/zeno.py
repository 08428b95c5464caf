"""Switch counting and Zeno / chattering classification.

From a trace (`analyze_switching`): per agent, switch counts per edge, dwell
times and a verdict:

- ``'zeno'``: event times accumulate; the accumulation time is estimated
  from the geometric tail of the inter-event intervals,
  ``t_Z = t_last + d_last r / (1 - r)`` with ``r`` the mean ratio of
  successive intervals (exact for the bouncing ball);
- ``'chattering'``: a pair of edges ``A -> B``, ``B -> A`` alternating with
  dwell times shorter than ``dwell`` at least ``repeats`` times in a row;
- ``'frequent'``: many switches, but none of the above;
- ``'none'``: few, well separated switches.

Fixed event counts alone misclassify long runs, which is why the verdict
looks at the shape of the interval sequence, not its length.

Statically (`zeno_candidates`): cycles of the automaton graph whose guards can
all hold at one state, i.e. hysteresis pairs without a gap.
"""

from collections import Counter
from dataclasses import asdict, dataclass, field
from itertools import product

import numpy as np

__all__ = ["AgentSwitching", "SwitchingReport", "analyze_switching", "zeno_candidates",
           "geometric_tail"]


@dataclass
class AgentSwitching:
    """Switching statistics of one agent (times in s)."""

    agent: str
    verdict: str
    switches: int
    per_edge: dict = field(default_factory=dict)
    dwell_min: float | None = None
    dwell_median: float | None = None
    accumulation_time: float | None = None
    chattering_edges: list = field(default_factory=list)


@dataclass
class SwitchingReport:
    """Per-agent switching statistics of a trace.

    Attributes
    ----------
    agents : dict
        Agent label -> `AgentSwitching`.
    dwell : float
        Dwell threshold used for chattering, s.
    accumulation_time : float or None
        Earliest estimated Zeno time over all agents.
    status : str
        The run's status.
    """

    agents: dict
    dwell: float
    status: str

    @property
    def accumulation_time(self):
        times = [a.accumulation_time for a in self.agents.values() if a.verdict == "zeno"]
        return min(times) if times else None

    @property
    def verdict(self):
        """Worst verdict over agents: zeno > chattering > frequent > none."""
        order = ["none", "frequent", "chattering", "zeno"]
        return max((a.verdict for a in self.agents.values()), key=order.index, default="none")

    def to_dict(self):
        """JSON-able form."""
        return {"dwell": self.dwell, "status": self.status, "verdict": self.verdict,
                "accumulation_time": self.accumulation_time,
                "agents": {k: asdict(v) for k, v in self.agents.items()}}


def tail_estimate(times, tail=8):
    """Geometric-tail fit of the last ``tail`` inter-event intervals.

    Parameters
    ----------
    times : array_like
        Event times, s (duplicates, i.e. jumps at one instant, count once).
    tail : int
        Number of trailing intervals examined.

    Returns
    -------
    (t_z, ratio, last) or None
        Estimated accumulation time ``t_last + d_last r / (1 - r)`` [s], the
        mean ratio ``r`` of successive intervals and the last interval [s];
        None unless the trailing intervals strictly shrink.
    """
    times = np.unique(np.asarray(times, dtype=float))
    if times.size < tail + 1:
        return None
    d = np.diff(times[-(tail + 1):])
    if not np.all(d[1:] < d[:-1]):
        return None
    r = float(np.exp(np.mean(np.log(d[1:] / d[:-1]))))
    return float(times[-1] + d[-1] * r / (1.0 - r)), r, float(d[-1])


def geometric_tail(times, tail=8):
    """Accumulation time estimated from the last ``tail`` intervals.

    Returns
    -------
    float or None
        ``t_Z`` of `tail_estimate` when the trailing intervals strictly
        shrink, else None.
    """
    fit = tail_estimate(times, tail)
    return None if fit is None else fit[0]


def analyze_switching(trace, dwell=None, repeats=3, tail=8, frequent=20):
    """Classify the switching of every agent of a trace.

    Parameters
    ----------
    trace : Trace
    dwell : float, optional
        Chattering threshold, s. Default: ``2 ts`` in sampled semantics,
        ``1e-3`` of the run's duration in continuous time.
    repeats : int
        Alternations shorter than ``dwell`` needed to call it chattering.
    tail : int
        Intervals used by the geometric-tail Zeno test.
    frequent : int
        Switch count above which a non-Zeno, non-chattering agent is
        ``'frequent'``.

    Returns
    -------
    SwitchingReport
    """
    t0 = float(trace.t[0]) if trace.t.size else 0.0
    t1 = float(trace.t[-1]) if trace.t.size else 0.0
    if dwell is None:
        sem = trace.semantics or {}
        dwell = 2.0 * sem["ts"] if sem.get("name") == "sampled" else 1e-3 * max(t1 - t0, 1e-12)
    detected = trace.zeno_detected or {}
    agents = {}
    for label in trace.agents:
        evs = [e for e in trace.events if e.agent == label and e.predicate != "initial"]
        times = np.array([e.t for e in evs])
        per_edge = dict(Counter(e.edge for e in evs))
        bounds = np.concatenate([[t0], times, [t1]]) if times.size else np.array([t0, t1])
        dw = np.diff(bounds)[1:-1] if times.size > 1 else np.array([])
        verdict, t_z, chat = "none", None, []
        if detected.get("agent") == label:
            verdict, t_z = "zeno", detected.get("accumulation_time")
        else:
            t_z = geometric_tail(times, tail)
            if t_z is not None and t_z <= t1 + 10 * (times[-1] - times[-2]):
                verdict = "zeno"
            else:
                t_z = None
        if verdict == "none":
            chat = _chattering(evs, dwell, repeats)
            if chat:
                verdict = "chattering"
            elif len(evs) > frequent:
                verdict = "frequent"
        agents[label] = AgentSwitching(
            label, verdict, len(evs), per_edge,
            float(dw.min()) if dw.size else None, float(np.median(dw)) if dw.size else None,
            t_z, chat)
    return SwitchingReport(agents, float(dwell), trace.status)


def _chattering(evs, dwell, repeats):
    """Edge pairs A->B, B->A alternating faster than ``dwell``, ``repeats`` times in a row."""
    found = set()
    run = 0
    for prev, cur in zip(evs, evs[1:]):
        fast = cur.t - prev.t < dwell
        back = prev.source == cur.target and prev.target == cur.source
        run = run + 1 if (fast and back) else 0
        if run >= repeats:
            found.add(tuple(sorted((prev.edge, cur.edge))))
    return [list(p) for p in sorted(found)]


def zeno_candidates(automaton, params=None):
    """Cycles of the automaton whose guards leave no hysteresis gap.

    For every simple cycle of edges, the guards are compared atom by atom:
    atoms of the same function (same callable) constrain its value to
    intervals ``(-inf, level]`` or ``[level, inf)``; if for every shared
    function the intervals of all edges of the cycle intersect, the whole
    cycle can be enabled at one state and is a Zeno candidate. A cycle with a
    reset, a disjunction or negation, or unrelated atoms cannot be decided
    this way and is reported as ``'undecided'``.

    Parameters
    ----------
    automaton : Automaton
    params : dict, optional
        Needed when thresholds are callables of the parameters.

    Returns
    -------
    list of dict
        ``{"cycle": [edge names], "verdict": "candidate"|"undecided", "reason": str}``;
        cycles with a gap are not listed.
    """
    g = automaton.graph
    out = []
    import networkx as nx   # loaded where cycles are asked for (start-up time)

    for nodes in nx.simple_cycles(nx.DiGraph(g)):
        hops = list(zip(nodes, nodes[1:] + nodes[:1]))
        choices = [[d["edge"] for d in g.get_edge_data(u, v).values()] for u, v in hops]
        for edges in product(*choices):
            res = _gap(edges, params)
            if res is not None:
                out.append({"cycle": [e.name for e in edges], "verdict": res[0], "reason": res[1]})
    return out


def _gap(edges, params):
    """None when the cycle has a hysteresis gap, else (verdict, reason)."""
    names = ", ".join(e.name for e in edges)
    if any(e.reset is not None for e in edges):
        return ("undecided", f"cycle {names} has a reset; guards after it cannot be compared statically")
    per_fn = {}
    n_atoms = 0
    for e in edges:
        atoms = e.guard.conjuncts()
        if atoms is None:
            return ("undecided", f"guard of {e.name!r} uses | or ~")
        n_atoms += len(atoms)
        for atom in atoms:
            if callable(atom.level) and params is None:
                return ("undecided", f"threshold of {atom} depends on parameters; pass params")
            lev = np.asarray(atom.level_value(params or {}), dtype=float)
            lo, hi = per_fn.get(id(atom.fn), (np.full(lev.shape, -np.inf), np.full(lev.shape, np.inf)))
            if atom.sense == "below":
                hi = np.minimum(hi, lev)
            else:
                lo = np.maximum(lo, lev)
            per_fn[id(atom.fn)] = (lo, hi)
    if len(edges) > 1 and len(per_fn) == n_atoms:
        return ("undecided", f"edges {names} share no guard function; no threshold to compare")
    overlap = np.ones((), dtype=bool)
    for lo, hi in per_fn.values():
        overlap = overlap & (lo <= hi)
    if np.any(overlap):
        return ("candidate", f"guards of {names} can all hold at one state (no hysteresis gap)")
    return None
