"""An independent check that a `Trace` is a solution of its declaration.

`check_solution` re-derives every stored sample of a trace from the
declaration (the `System` callbacks, guards and resets) with code of its
own: it does not call the engine that produced the trace
(``hybrid/engine.py``, ``continuous.py``, ``sampled.py``, ``watchdog.py``),
only the declaration's callbacks, :func:`hybrid.rk4_step` (the *definition*
of the sampled plant step), the Filippov combination of
:mod:`hybrid.filippov` and ``scipy.integrate.solve_ivp``. A run counted as
evidence should pass it.

Rules (numbered as the docstring of `check_solution` refers to them):

1. **Segments** (continuous time). The samples are cut into maximal runs
   with one jump count ``j`` and one sliding set (``trace.sliding``), and
   further at *crossing nodes*: a sample where a watched surface sits in
   the zero band (``|s| <= side_band * event_tol``) and after which its
   sign differs. On each segment the modes, the side of every surface off
   sliding (``sign(s)`` of its samples outside the zero band) and the
   sliding set are held; the sliding surfaces get the Filippov equivalent
   value (:func:`hybrid.filippov.equivalent_sigma`). A surface that never
   leaves the zero band on a segment (just after a sliding exit, say) has
   no side to read: both sides are tried and the better one is kept; so is
   each piece of a run of two or more samples in the zero band (a crossing
   located at the first, a return or a sliding start at the last, a side
   corrected at one in between: no sample tells the side between), the
   segment being cut at every sample of the run. A
   surface function that jumps across zero at a sample (a first-order
   look-ahead of ``LOOKAHEAD * max(1, |t|)`` from it has the new sign) is
   crossed there: that sample is the crossing node.
   The dynamics are re-integrated with ``solve_ivp`` (``DOP853``, a tenth
   of the trace's ``rtol``/``atol``) from the segment's first sample
   through its samples, restarted from the trace's own sample every
   ``window`` samples (the windows overlap by one sample, so every sample
   but a segment's first is predicted from an earlier one; by default
   from the one before it: the local error, which is what a solver's
   tolerance bounds. Over a longer window the residual also holds the
   flow's amplification of the earlier samples' local errors, which no
   tolerance bounds, and an honest trace of an ill-conditioned stretch
   fails it: measured in docs/interfaces.md), and at every
   sample where a declared kink of the flow (``Location(kinks=...)``) sits
   in the zero band, where the engine restarted the solver. The residual
   of a sample is ``max_i |x_i - x_ref_i| / (atol + rtol |x_ref_i|)`` with
   the trace's own tolerances; a sample passes when it is at most
   ``factor``. Under ``sliding='none'`` / ``'boundary_layer'`` the sides
   are ``sign(s)`` / ``clip(s / boundary_width, -1, 1)`` evaluated along
   the reference, as the semantics define them.
2. **Sides** (continuous, ``sliding='filippov'``). Within one jump count
   and sliding set, a surface of an agent's current location whose sign
   changes between two samples outside the zero band with no sample in the
   band between them crossed without an integration stop: a ``'side'``
   violation (agent, surface, time), unless the function jumps across
   zero at the earlier sample (rule 1's look-ahead).
3. **Events.** For every ``trace.events`` entry the pre-jump sample (the one
   before the first sample with the event's ``j``, same time) and the
   post-jump sample exist; the agent's modes before/after are the edge's
   source/target and no other agent's mode changes; the edge's guard holds
   at the pre-jump state with the semantics' tolerance (``event_tol``
   continuous, 0 sampled), else ``'guard'``; the post-jump state equals
   ``edge.reset(pre)`` (the pre state without a reset) within the
   round-off tolerance of rule 4, else ``'reset'``. The mode vector must not
   change without a jump (``'reset'``).
4. **Zero-order hold** (sampled). The sample times are ``min(t0 + k ts,
   t1)``; each regular sample equals the hold step from the previous stored
   state (after that instant's jumps): ``S = sign(s)`` where ``|s| >
   surface_tol`` else 0 (the locations' own surface functions), ``U =
   control(t_k, x, p, modes, S)``, then ``substeps`` steps of
   :func:`hybrid.rk4_step` of ``plant`` (never ``plant_step``: a compiled
   kernel is checked against the plain plant), or of the flow with ``S``
   held; an adaptive ``plant_method`` is integrated by ``solve_ivp`` with
   the trace's method and tolerances. The residual is ``max_i |dx_i| /
   (zoh_tol (1 + |x_ref_i|))``; a sample passes when it is at most 1
   (``zoh_tol = 1e-12``: the step is deterministic arithmetic, the honest
   residual is 0 or a few ulps). After the jumps of a sample no outgoing
   guard of the new modes may hold (urgency): ``'guard'``.
5. A trace whose status is not ``'finished'`` is checked up to its last
   sample (rule 4's urgency is not asked of its last instant).
6. **On the surface** (continuous, ``sliding='filippov'``). Every sample of
   a sliding set lies in the zero band of each surface slid on, else a
   ``'side'`` violation: the equivalent flow keeps ``s`` where it is, so a
   motion that drifted off its surface while "sliding" passes rule 1, but
   a Filippov sliding motion lies on the surface. A sample outside the band
   whose distance to the surface (linearised: ``|s| |g_i| / |g|^2`` for the
   gradient ``g``) is within ``factor`` units of rule 1 is on it within the
   trace's tolerance: near U3's singularity the surfaces' gradients are in
   the hundreds, and ``|s| = 1e-5`` is a few nanometres. A function that jumps off
   zero at the last sample of the set (on the surface so measured
   ``LOOKAHEAD * max(1, |t|)`` before it, back along the chord from the
   previous sample) ends the sliding there, as the engine leaves a surface
   that jumped (``gate_ca`` where ``gamma`` changes sign).
7. **Urgency** (continuous). At every sample that no jump follows at its
   instant (and, by rule 5, not at the last sample of a run that did not
   finish), no outgoing guard of an agent's location holds with every atom
   farther than the zero band (``side_band * event_tol``) inside it: an
   urgent edge fires at the crossing of its guard, so a guard held beyond
   the band while flowing was crossed without firing: ``'guard'``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from .automaton import Automaton, DeclarationError, System, pick
from .batch import BatchParams
from .engine import rk4_step
from .filippov import equivalent_sigma
from .trace import Trace

__all__ = ["check_solution", "check_solutions", "SolutionCheck", "SegmentCheck", "Violation", "VIOLATION_KINDS",
           "DEFAULT_FACTOR", "DEFAULT_WINDOW", "ZOH_TOL", "SIDE_BAND"]

#: Kinds of `Violation`.
VIOLATION_KINDS = ("residual", "side", "guard", "reset", "zoh")
#: A continuous sample passes when its residual (in units of the trace's own
#: ``atol + rtol |x|``) is at most this (measured in docs/interfaces.md).
DEFAULT_FACTOR = 100.0
#: Samples per re-integration window of a continuous segment (rule 1): 1,
#: each sample predicted from the one before it (the local error). On the
#: continuous ``paper`` trace the windows of 10 samples used before gave
#: 1643 units at 45.93 s against at most 109 sample by sample, with a
#: reference converged to 1e-11 (docs/interfaces.md, solution check).
DEFAULT_WINDOW = 1
#: Relative round-off tolerance of the deterministic comparisons (rules 3, 4).
ZOH_TOL = 1e-12
#: Zero band of the side rule, in units of ``event_tol`` (rules 1, 2).
SIDE_BAND = 1e3
#: Relative step of the look-ahead that tells a surface function jumping across
#: zero at a sample (rule 2) from a sign change between samples.
LOOKAHEAD = 1e-7
#: Relative step of the gradient of a surface slid on (rule 6).
SURFACE_PROBE = 1e-7
#: Violations kept per kind (the counts are kept in full).
MAX_LISTED = 50
#: Instants whose last samples `check_solutions` gathers from its traces at
#: once (a block of ``GATHER_INSTANTS x traces x n_state`` floats).
GATHER_INSTANTS = 256


@dataclass(frozen=True)
class Violation:
    """One way in which a trace is not a solution.

    Attributes
    ----------
    kind : {'residual', 'side', 'guard', 'reset', 'zoh'}
    t : float
        Time of the offending sample or event, s.
    agent : str or None
        Agent label, when one agent is concerned.
    detail : str
    """

    kind: str
    t: float
    agent: str | None
    detail: str


@dataclass(frozen=True)
class SegmentCheck:
    """The re-integration of one segment (rule 1) or one hold step (rule 4).

    Attributes
    ----------
    start, end : float
        Times of its first and last samples, s.
    j : int
        Jump count.
    n_samples : int
    worst_residual : float
        Largest residual of its samples (0 for a single sample).
    worst_t : float
        Time of that sample.
    component : int or None
        State component of the worst residual.
    agent : str or None
        Agent owning that component (``owners`` of `check_solution`).
    cause : str
        What opened the segment: ``'start'``, ``'jump agent:edge'``,
        ``'crossing agent:surface'``, ``'sliding'``, ``'hold'`` (sampled).
    sliding : tuple of str
        ``agent:surface`` slid on.
    """

    start: float
    end: float
    j: int
    n_samples: int
    worst_residual: float
    worst_t: float
    component: int | None
    agent: str | None
    cause: str
    sliding: tuple = ()


@dataclass(frozen=True)
class SolutionCheck:
    """Result of `check_solution`.

    Attributes
    ----------
    ok : bool
        No violation.
    worst_residual : float
        Largest residual over all samples (continuous: units of the trace's
        tolerances, passes at ``factor``; sampled: units of ``zoh_tol (1 +
        |x|)``, passes at 1).
    segments : tuple of SegmentCheck
        Continuous: one per segment; sampled: one per maximal run of hold
        steps with one jump count.
    violations : tuple of Violation
        At most `MAX_LISTED` per kind; ``counts`` has them all.
    counts : dict
        Violations per kind.
    message : str
    semantics : str
    n_segments, n_samples : int
        Segments and samples checked.
    factor : float
        The residual bound (1 for sampled traces, in their units).
    tolerances : dict
        The tolerances used (reference ``rtol``/``atol``, ``window``,
        ``side_band``, ``zoh_tol``, ...).
    status : str
        The trace's status.
    """

    ok: bool
    worst_residual: float
    segments: tuple
    violations: tuple
    counts: dict
    message: str
    semantics: str
    n_segments: int
    n_samples: int
    factor: float
    tolerances: dict = field(default_factory=dict)
    status: str = "finished"

    def to_dict(self):
        """JSON-able document (segments and violations as dicts)."""
        d = asdict(self)
        d["segments"] = [asdict(s) for s in self.segments]
        d["violations"] = [asdict(v) for v in self.violations]
        return d

    def worst_segments(self, k=5):
        """The ``k`` segments with the largest residuals, worst first."""
        return sorted(self.segments, key=lambda s: -s.worst_residual)[:k]


class _Violations:
    def __init__(self):
        self.items, self.counts = [], {k: 0 for k in VIOLATION_KINDS}

    def add(self, kind, t, agent, detail):
        self.counts[kind] += 1
        if self.counts[kind] <= MAX_LISTED:
            self.items.append(Violation(kind, float(t), agent, detail))


# ============================================================================ evaluation


class _Callbacks:
    """The declaration's callbacks at one state, for single-run or batched systems."""

    def __init__(self, system, params):
        self.sys = system
        self.batched = system.batched
        self.p = BatchParams([params]) if system.batched else dict(params)

    def _x(self, x):
        return x[None, :] if self.batched and x.ndim == 1 else x

    def surfaces(self, t, x, modes):
        """``(n_agents, n_slots)`` values from the locations' surface functions
        and the used mask."""
        sys = self.sys
        values = np.zeros((sys.n_agents, max(1, sys.n_slots)))
        used = np.zeros_like(values, dtype=bool)
        xx = self._x(x)
        memo = {}
        for i, ag in enumerate(sys.agents):
            loc = ag.automaton.locations[modes[i]]
            for jj, s in enumerate(loc.surfaces):
                v = memo.get(id(s))
                if v is None:
                    v = memo[id(s)] = np.ravel(np.asarray(s(t, xx, self.p), dtype=float))
                values[i, jj] = pick(v, ag.copy) if v.size > 1 else float(v[0])
                used[i, jj] = True
        return values, used

    def guard(self, edge, agent, t, x, tol, cache=None):
        """Whether ``edge``'s guard holds for ``agent`` (``cache``: `Guard.holds`'s, one point)."""
        return _for_copy(self.guard_values(edge, t, x, tol, cache), agent)

    def guard_values(self, edge, t, x, tol, cache=None):
        """``edge``'s guard at one point, flat: one entry per copy of a family (or one)."""
        return np.ravel(np.asarray(edge.guard.holds(t, self._x(x), self.p, tol, cache)))

    def reset(self, edge, agent, t, x):
        if edge.reset is None:
            return np.array(x)
        xx = self._x(x)
        out = edge.reset(t, xx, self.p, agent.copy) if agent.automaton.copies > 1 else edge.reset(t, xx, self.p)
        out = np.asarray(out, dtype=float)
        return out[0] if self.batched else out

    def rhs(self, t, x, modes, sigma):
        """Continuous-time right-hand side (single-run systems)."""
        return self.sys.rhs(t, x, self.p, modes, sigma)

    def hold_step(self, t, h, x, modes, S, sem):
        """The zero-order-hold step of rule 4 from ``(t, x)`` over ``h``."""
        sys = self.sys
        if self.batched:
            X, M, S1 = x[None, :], np.asarray(modes)[None, :], S[None]
            U = sys.control(t, X, self.p, M, S1) if sys.control is not None else None
            if sys.control is not None:
                def f(tt, xx):
                    return np.asarray(sys.plant(tt, xx, self.p, M, U), dtype=float)
            else:
                def f(tt, xx):
                    return np.asarray(sys.flow(tt, xx, self.p, M, S1), dtype=float)
            x0 = X
        else:
            U = sys.compute_control(t, x, self.p, modes, S) if sys.has_control() else None

            def f(tt, xx):
                return sys.compute_plant(tt, xx, self.p, modes, U, S)
            x0 = x
        if sem["plant_method"] == "rk4":
            n = int(sem["substeps"])
            hh = h / n
            xx = x0
            for s in range(n):
                xx = rk4_step(f, t + s * hh, hh, xx)
            return xx[0] if self.batched else xx
        fun = f if not self.batched else (lambda tt, y: f(tt, y[None, :])[0])
        from scipy.integrate import solve_ivp   # loaded on first use (start-up time)
        sol = solve_ivp(fun, (t, t + h), x, method=sem["plant_method"], rtol=sem["rtol"], atol=sem["atol"])
        return sol.y[:, -1]


def _residual(x, ref, scale, rtol, atol):
    """``max |x - ref| / (atol + rtol scale)`` and the component where it is largest."""
    r = np.abs(np.asarray(x) - ref) / (atol + rtol * scale)
    if not np.all(np.isfinite(r)):
        return math.inf, int(np.flatnonzero(~np.isfinite(r))[0])
    k = int(np.argmax(r))
    return float(r[k]), k


# ============================================================================ the check


def check_solution(system, trace, *, factor=DEFAULT_FACTOR, window=DEFAULT_WINDOW, side_band=SIDE_BAND,
                   zoh_tol=ZOH_TOL, ref_rtol=None, ref_atol=None, owners=None):
    """Check that ``trace`` is a solution of ``system`` (rules 1-7 of :mod:`hybrid.verify`).

    Parameters
    ----------
    system : System or Automaton
        The declaration the trace was simulated from (same parameters: the
        trace's ``params`` are passed to every callback).
    trace : Trace
    factor : float
        Rule 1: a continuous sample passes when its residual, in units of
        the trace's ``atol + rtol |x|``, is at most ``factor``.
    window : int or None
        Rule 1: stored samples per re-integration before restarting from
        the trace's own sample (None: the whole segment from its first
        sample, the global error).
    side_band : float
        Rules 1-2: the zero band ``|s| <= side_band * event_tol``.
    zoh_tol : float
        Rules 3-4: relative round-off tolerance of deterministic steps.
    ref_rtol, ref_atol : float, optional
        Tolerances of the reference integration (default: a tenth of the
        trace's, ``rtol`` at least ``1e-13``).
    owners : array_like of int, optional
        Agent index of every state component, to name the agent of a
        segment's worst residual.

    Returns
    -------
    SolutionCheck

    Raises
    ------
    DeclarationError
        A system that does not match the trace (agents), or a batched
        system with a continuous-time trace.
    ValueError
        A trace without a known semantics.
    """
    return _check(system, trace, factor, window, side_band, zoh_tol, ref_rtol, ref_atol, owners)


def _check(system, trace, factor, window, side_band, zoh_tol, ref_rtol, ref_atol, owners, held=None):
    """`check_solution`; ``held``: the sampled trace's hold pass done already
    (`check_solutions`), ``(refs, urgency)`` as `_hold_pass` gives them."""
    if isinstance(system, Automaton):
        system = System([system])
    if not isinstance(system, System):
        raise TypeError(f"check_solution system: expected an Automaton or System, got {type(system).__name__}")
    if not isinstance(trace, Trace):
        raise TypeError(f"check_solution trace: expected a hybrid.Trace, got {type(trace).__name__}")
    if system.labels != list(trace.agents):
        raise DeclarationError(f"check_solution: the system's agents {system.labels} are not the trace's "
                               f"{list(trace.agents)}")
    for i, ag in enumerate(system.agents):
        if list(ag.automaton.location_names) != list(trace.location_names[i]):
            raise DeclarationError(f"check_solution: agent {ag.label!r} has locations "
                                   f"{ag.automaton.location_names}, the trace {trace.location_names[i]}")
    sem = dict(trace.semantics or {})
    name = sem.get("name")
    if name not in ("continuous", "sampled"):
        raise ValueError(f"check_solution: trace semantics {name!r} is not 'continuous' or 'sampled'")
    if name == "continuous" and system.batched:
        raise DeclarationError("check_solution: a System(batched=True) has no continuous-time trace")
    if trace.x.ndim != 2 or trace.x.shape[0] != trace.t.size:
        raise ValueError("check_solution: trace arrays of inconsistent shapes")
    cb = _Callbacks(system, trace.params)
    viol = _Violations()
    owners = None if owners is None else np.asarray(owners, dtype=int)
    tol = float(sem["event_tol"]) if name == "continuous" else 0.0
    _check_events(system, trace, cb, tol, zoh_tol, viol)
    if name == "continuous":
        rtol, atol = float(sem["rtol"]), float(sem["atol"])
        r_rtol = max(rtol / 10.0, 1e-13) if ref_rtol is None else float(ref_rtol)
        r_atol = atol / 10.0 if ref_atol is None else float(ref_atol)
        segs = _Continuous(system, trace, cb, sem, viol, factor, window, side_band * float(sem["event_tol"]),
                           r_rtol, r_atol, owners).run()
        _check_urgency(system, trace, cb, side_band * float(sem["event_tol"]), viol)
        tolerances = {"rtol": rtol, "atol": atol, "ref_rtol": r_rtol, "ref_atol": r_atol, "ref_method": "DOP853",
                      "window": window, "side_band": side_band * float(sem["event_tol"]), "zoh_tol": zoh_tol,
                      "event_tol": float(sem["event_tol"])}
        bound = float(factor)
    else:
        segs = _check_sampled(system, trace, cb, sem, viol, zoh_tol, owners, held)
        tolerances = {"zoh_tol": zoh_tol, "surface_tol": float(sem["surface_tol"]), "ts": float(sem["ts"]),
                      "plant_method": sem["plant_method"], "substeps": int(sem["substeps"])}
        bound = 1.0
    worst = max((s.worst_residual for s in segs), default=0.0)
    n_bad = sum(viol.counts.values())
    ok = n_bad == 0
    unit = "(atol + rtol |x|)" if name == "continuous" else "zoh_tol (1 + |x|)"
    if ok:
        message = (f"solution: {trace.t.size} samples in {len(segs)} segments, {len(trace.events)} events; "
                   f"worst residual {worst:.3g} {unit} <= {bound:g}")
    else:
        kinds = ", ".join(f"{v} {k}" for k, v in viol.counts.items() if v)
        first = viol.items[0] if viol.items else None
        message = (f"not a solution: {n_bad} violations ({kinds}); worst residual {worst:.3g} {unit} "
                   f"(bound {bound:g})" + (f"; first: {first.kind} at t={first.t!r}"
                                           + (f" ({first.agent})" if first.agent else "") + f": {first.detail}"
                                           if first else ""))
    if trace.status != "finished":
        message += f"; the run ended '{trace.status}', checked up to t={float(trace.t[-1])!r}"
    return SolutionCheck(ok=ok, worst_residual=worst, segments=tuple(segs),
                         violations=tuple(sorted(viol.items, key=lambda v: (v.t, v.kind))),
                         counts=dict(viol.counts), message=message, semantics=name, n_segments=len(segs),
                         n_samples=int(trace.t.size), factor=bound, tolerances=tolerances, status=trace.status)


def check_solutions(batch, systems, traces, *, factor=DEFAULT_FACTOR, window=DEFAULT_WINDOW,
                    side_band=SIDE_BAND, zoh_tol=ZOH_TOL, ref_rtol=None, ref_atol=None, owners=None):
    """`check_solution` of several traces, the sampled ones' hold steps and
    urgency checks evaluated together.

    Rule 4's first pass (a hold step into every instant, the urgency after
    its jumps) is nearly all the work of a sampled check and costs the same
    Python work per instant for one run as for a few: for sampled traces on
    one instant grid it is done once per instant for all of them, over
    ``batch``; everything else is each trace's own `check_solution`. The
    results are those of ``check_solution(systems[i], traces[i], ...)``
    (the callbacks of a batch answer for each run as for the run alone).

    Parameters
    ----------
    batch : System
        ``System(batched=True)`` of the traces' runs: its callbacks, given
        the `BatchParams` of the traces' ``params`` in order, answer for
        each trace's run.
    systems : sequence of System or Automaton
        Per trace, its declaration as `check_solution` takes it.
    traces : sequence of Trace
    factor, window, side_band, zoh_tol, ref_rtol, ref_atol, owners
        As in `check_solution`, for every trace.

    Returns
    -------
    list of SolutionCheck
        One per trace, in order.
    """
    systems, traces = list(systems), list(traces)
    if len(systems) != len(traces):
        raise ValueError(f"check_solutions: {len(systems)} systems for {len(traces)} traces")
    options = (factor, window, side_band, zoh_tol, ref_rtol, ref_atol, owners)
    helds = _hold_passes(batch, traces) if len(traces) > 1 else None
    if helds is None:
        return [_check(sys_, tr, *options) for sys_, tr in zip(systems, traces)]
    return [_check(sys_, tr, *options, held=held) for sys_, tr, held in zip(systems, traces, helds)]


def _hold_passes(batch, traces):
    """`_hold_pass` of every trace, done together over ``batch``, or None
    when the traces do not share what that needs: sampled fixed-step
    semantics, one instant grid, ``batch``'s agents (each trace then gets its
    own pass, and `check_solution` its usual errors)."""
    if not (isinstance(batch, System) and batch.batched and all(isinstance(tr, Trace) for tr in traces)):
        return None
    sem = dict(traces[0].semantics or {})
    keys = ("name", "ts", "surface_tol", "plant_method", "substeps")
    if sem.get("name") != "sampled" or sem.get("plant_method") != "rk4":
        return None
    grid = _instants(traces[0].t)[0]
    for tr in traces:
        tsem = dict(tr.semantics or {})
        if (any(tsem.get(k) != sem.get(k) for k in keys) or list(tr.agents) != batch.labels
                or tr.x.ndim != 2 or tr.x.shape != (tr.t.size, traces[0].x.shape[1])
                or tr.modes.shape != (tr.t.size, batch.n_agents)):
            return None
        starts = _instants(tr.t)[0]
        if starts.size != grid.size or not np.array_equal(tr.t[starts], traces[0].t[grid]):
            return None
    return _BatchHold(batch, traces, sem).run()


class _BatchHold:
    """`_hold_pass` of several traces on one instant grid, instant by
    instant for all of them: rows of ``batch``'s callbacks are the traces."""

    def __init__(self, batch, traces, sem):
        self.sys, self.traces, self.sem = batch, traces, sem
        self.P = BatchParams([tr.params for tr in traces])
        self.m = len(traces)
        # each automaton with the system index of its first agent (its copies
        # follow) and which surface slots each of its locations has
        self.families, base = [], 0
        for a in batch.automata:
            table = np.zeros((len(a.locations), max(1, a.n_surfaces)), dtype=bool)
            for li, loc in enumerate(a.locations):
                table[li, :len(loc.surfaces)] = True
            self.families.append((a, base, table))
            base += a.copies

    def run(self):
        traces, m, sem = self.traces, self.m, self.sem
        stol = float(sem["surface_tol"])
        bounds = [_instants(tr.t) for tr in traces]
        ends = np.array([e for _, e in bounds])            # (m, n_instants)
        sizes = np.array([tr.t.size for tr in traces])
        finished = np.array([tr.status == "finished" for tr in traces])
        t = traces[0].t[bounds[0][0]]                      # the shared instant times
        n_inst = ends.shape[1]
        refs = np.empty((max(0, n_inst - 1), m, traces[0].x.shape[1]))
        urgency = [[] for _ in traces]
        X = M = None
        for g in range(n_inst):
            if g:
                S = self.sides(float(t[g - 1]), X, M, stol)
                refs[g - 1] = self.hold_step(float(t[g - 1]), float(t[g] - t[g - 1]), X, M, S)
            if g % GATHER_INSTANTS == 0:
                # the last samples of the next instants of every trace, gathered together (not row by row)
                block = ends[:, g:g + GATHER_INSTANTS]
                XB = np.stack([tr.x[e] for tr, e in zip(traces, block)], axis=1)
                MB = np.stack([tr.modes[e] for tr, e in zip(traces, block)], axis=1)
            b = ends[:, g]
            X, M = XB[g % GATHER_INSTANTS], MB[g % GATHER_INSTANTS]
            # urgency: after the jumps of this instant no guard holds (rule 5: not at a last sample
            # of a run that did not finish)
            self.urgent(float(t[g]), X, M, b, (b < sizes - 1) | finished, urgency)
        # each trace's hold steps a view of the one array (no second copy of them all)
        return [(refs[:, i], urgency[i]) for i in range(m)]

    def sides(self, t, X, M, stol):
        """`_sides` of every row: the signs of its locations' surfaces off
        ``stol``, slot by slot for all copies of a family at once (the
        surfaces of the locations some row is in, each evaluated once)."""
        sys, m = self.sys, self.m
        values = np.zeros((m, sys.n_agents, max(1, sys.n_slots)))
        used = np.zeros_like(values, dtype=bool)
        memo = {}
        for a, base, table in self.families:
            cols = slice(base, base + a.copies)
            Ma = M[:, cols]
            present = set(np.unique(Ma).tolist())
            used[:, cols, :table.shape[1]] = table[Ma]
            for jj in range(table.shape[1]):
                choices = []
                for li, loc in enumerate(a.locations):
                    v = 0.0
                    if li in present and jj < len(loc.surfaces):
                        s = loc.surfaces[jj]
                        v = memo.get(id(s))
                        if v is None:
                            v = memo[id(s)] = np.asarray(s(t, X, self.P), dtype=float).reshape(m, -1)
                    choices.append(v)
                values[:, cols, jj] = np.choose(Ma, choices)
        return np.where(used & (np.abs(values) > stol), np.sign(values), 0.0)

    def hold_step(self, t, h, X, M, S):
        """`_Callbacks.hold_step` of every row (fixed steps of `rk4_step`)."""
        sys, P = self.sys, self.P
        if sys.control is not None:
            U = sys.control(t, X, P, M, S)

            def f(tt, xx):
                return np.asarray(sys.plant(tt, xx, P, M, U), dtype=float)
        else:
            def f(tt, xx):
                return np.asarray(sys.flow(tt, xx, P, M, S), dtype=float)
        n = int(self.sem["substeps"])
        hh = h / n
        xx = X
        for s in range(n):
            xx = rk4_step(f, t + s * hh, hh, xx)
        return xx

    def urgent(self, t, X, M, ks, asked, found):
        """`_urgent` of the rows ``asked``: per row and agent, the first
        outgoing edge of its location whose guard holds is a violation
        (appended to the row's ``found`` in agent order)."""
        cache, held, hits = {}, {}, []
        for a, base, _ in self.families:
            Ma = M[:, base:base + a.copies]
            for li, edges in enumerate(a.outgoing):
                here = asked[:, None] & (Ma == li)
                for e in edges:
                    if not here.any():
                        break
                    h = held.get(id(e))
                    if h is None:
                        h = held[id(e)] = np.asarray(e.guard.holds(t, X, self.P, 0.0, cache)).reshape(self.m, -1)
                    hit = here & h
                    if hit.any():
                        hits.extend((int(r), base + int(k), e) for r, k in np.argwhere(hit))
                        here = here & ~hit
        for r, i, e in sorted(hits, key=lambda hit: hit[:2]):
            found[r].append(_not_taken(t, self.sys.agents[i].label, e, int(ks[r])))


def _close(a, b, rel):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= rel * (1.0 + np.abs(b))))


def _check_events(system, trace, cb, tol, rel, viol):
    """Rule 3."""
    t, j, x, modes = trace.t, trace.j, trace.x, trace.modes
    first_of_j = {}
    for k in range(j.size):
        first_of_j.setdefault(int(j[k]), k)
    labels = system.labels
    for ev in trace.events:
        post = first_of_j.get(int(ev.j))
        if ev.agent not in labels:
            viol.add("guard", ev.t, ev.agent, f"event {ev.edge!r}: unknown agent")
            continue
        i = labels.index(ev.agent)
        ag = system.agents[i]
        edges = {e.name: e for e in ag.automaton.edges}
        edge = edges.get(ev.edge)
        if edge is None or edge.source != ev.source or edge.target != ev.target:
            viol.add("guard", ev.t, ev.agent, f"event {ev.edge!r} {ev.source}->{ev.target}: no such edge")
            continue
        if post is None or post == 0 or t[post] != ev.t or t[post - 1] != ev.t or j[post - 1] != ev.j - 1:
            viol.add("reset", ev.t, ev.agent, f"event {ev.edge!r} (j={ev.j}): no pre-/post-jump samples at "
                                              "its time")
            continue
        pre = post - 1
        src, dst = ag.automaton.index(edge.source), ag.automaton.index(edge.target)
        if modes[pre, i] != src or modes[post, i] != dst:
            viol.add("reset", ev.t, ev.agent, f"event {ev.edge!r}: modes {trace.location_names[i][modes[pre, i]]}"
                                              f" -> {trace.location_names[i][modes[post, i]]}, the edge says "
                                              f"{edge.source} -> {edge.target}")
        others = np.ones(len(labels), dtype=bool)
        others[i] = False
        if not np.array_equal(modes[pre, others], modes[post, others]):
            viol.add("reset", ev.t, ev.agent, f"event {ev.edge!r}: another agent's mode changed with it")
        xpre = np.array(x[pre])
        if not cb.guard(edge, ag, ev.t, xpre, tol):
            viol.add("guard", ev.t, ev.agent, f"event {ev.edge!r}: guard {edge.guard} does not hold at the "
                                              f"pre-jump state (tolerance {tol:g})")
        want = cb.reset(edge, ag, ev.t, xpre)
        if not _close(x[post], want, rel):
            d = float(np.max(np.abs(np.asarray(x[post]) - want))) if want.shape == x[post].shape else math.inf
            viol.add("reset", ev.t, ev.agent, f"event {ev.edge!r}: post-jump state differs from "
                                              f"{'the reset' if edge.reset else 'the pre-jump state'} "
                                              f"by {d:.3g}")
    # the modes change only at jumps
    same_j = j[1:] == j[:-1]
    changed = np.any(modes[1:] != modes[:-1], axis=1)
    for k in np.flatnonzero(same_j & changed)[:MAX_LISTED]:
        viol.add("reset", t[k + 1], None, f"modes change at sample {k + 1} without a jump")


# ---------------------------------------------------------------------------- sampled


def _check_sampled(system, trace, cb, sem, viol, rel, owners, held=None):
    """Rule 4; one `SegmentCheck` per run of hold steps with one jump count.

    Two passes: the hold step into every instant and the urgency after its
    jumps (`_hold_pass`, the declaration's callbacks, sample by sample; or
    ``held``, that pass done for several traces at once by
    `check_solutions`), then the comparisons of all instants at once (the
    grid, the held jump count and modes, the residuals), the violations in
    sample order and the segments from where the jump count changes.
    """
    t, j, x, modes = trace.t, trace.j, trace.x, trace.modes
    ts = float(sem["ts"])
    t0 = float(t[0])
    starts, ends = _instants(t)
    refs, urgency = _hold_pass(system, trace, cb, sem, starts, ends) if held is None else held
    for args in urgency:
        viol.add(*args)
    res = np.abs(x[starts[1:]] - refs) / (rel * (1.0 + np.abs(refs)))
    finite = np.isfinite(res)
    # the worst component of a sample, or its first non-finite one, and its residual
    worst = np.where(finite.all(axis=1), np.argmax(res, axis=1), np.argmax(~finite, axis=1))
    rows = np.arange(worst.size)
    r = np.where(finite[rows, worst], res[rows, worst], math.inf)
    # instant g's grid time, t0 + g ts (the engine's float arithmetic, elementwise) up to t[-1]
    t_end = float(t[-1])
    k_t = np.minimum(t0 + np.arange(starts.size) * ts, t_end)
    k_t[0] = t0
    ta = t[starts]
    off_grid = (ta != k_t) & ~(np.abs(ta - k_t) <= 1e-9 * ts)
    a_, p_ = starts[1:], ends[:-1]
    unheld = (j[a_] != j[p_]) | np.any(modes[a_] != modes[p_], axis=1)
    for g in np.flatnonzero(off_grid | np.r_[False, unheld | (r > 1.0)]).tolist():
        a = int(starts[g])
        if off_grid[g]:
            viol.add("zoh", t[a], None, f"sample {a} at t={float(t[a])!r} is not on the grid t0 + {g} ts = "
                                        f"{float(k_t[g])!r}")
        if not g:
            continue
        p, comp = int(ends[g - 1]), int(worst[g - 1])
        if unheld[g - 1]:
            viol.add("zoh", t[a], None, f"regular sample {a}: jump count or modes differ from the held ones")
        if r[g - 1] > 1.0:
            viol.add("zoh", t[a], _owner(system, owners, comp),
                     f"regular sample {a}: differs from the hold step from t={float(t[p])!r} by "
                     f"{abs(float(x[a][comp]) - float(refs[g - 1][comp])):.3g} at x[{comp}] "
                     f"(residual {float(r[g - 1]):.3g} zoh_tol (1 + |x|))")
    # a segment: the instants 1.. whose regular sample has one jump count, from the last sample before them
    if starts.size < 2:
        return []
    ja = j[a_]
    firsts = np.flatnonzero(np.r_[True, ja[1:] != ja[:-1]])
    segs = []
    for lo, hi in zip(firsts.tolist(), np.r_[firsts[1:], ja.size].tolist()):
        cur = {"start": float(t[p_[lo]]), "j": int(ja[lo]), "n": 1 + hi - lo, "end": float(t[a_[hi - 1]]),
               "worst": 0.0, "wt": float(t[p_[lo]]), "comp": None, "agent": None, "cause": "hold"}
        k = lo + int(np.argmax(r[lo:hi]))
        if r[k] > 0.0:
            comp = int(worst[k])
            cur.update(worst=float(r[k]), wt=float(t[a_[k]]), comp=comp, agent=_owner(system, owners, comp))
        segs.append(_seg(cur))
    return segs


def _instants(t):
    """``(starts, ends)``: the first and last sample of each instant of a
    sampled trace (the regular sample, then the post-jump ones)."""
    starts = np.flatnonzero(np.r_[True, t[1:] != t[:-1]])
    return starts, np.r_[starts[1:], t.size] - 1


def _hold_pass(system, trace, cb, sem, starts, ends):
    """Rule 4's first pass over one trace: the hold step into every instant
    from the last state of the instant before, and the urgency after the
    jumps of every instant. The last state of an instant is one array for
    its urgency check and the hold step from it, so that a model
    remembering work per state array (docs/design.md §4) does it once.

    Returns
    -------
    refs : ndarray, shape (n_instants - 1, n_state)
        ``refs[g - 1]``: the hold step into instant ``g``.
    urgency : list of tuple
        The urgency violations found, as `_Violations.add` arguments, in
        sample order.
    """
    t, x, modes = trace.t, trace.x, trace.modes
    n = t.size
    stol = float(sem["surface_tol"])
    finished = trace.status == "finished"
    refs = np.empty((starts.size - 1, x.shape[1]))
    urgency = []
    last = None
    for g, (a, b) in enumerate(zip(starts, ends)):
        if g:
            p = ends[g - 1]
            mp = np.array(modes[p])
            S = _sides(cb, t[p], last, mp, stol)
            refs[g - 1] = cb.hold_step(float(t[p]), float(t[a] - t[p]), last, mp, S, sem)
        last = np.array(x[b])
        # urgency: after the jumps of this instant no guard holds
        if b < n - 1 or finished:
            _urgent(system, cb, float(t[b]), last, modes[b], b, urgency)
    return refs, urgency


def _seg(c):
    return SegmentCheck(start=c["start"], end=c.get("end", c["start"]), j=c["j"], n_samples=int(c["n"]),
                        worst_residual=c["worst"], worst_t=c["wt"], component=c["comp"], agent=c["agent"],
                        cause=c["cause"])


def _owner(system, owners, comp):
    if owners is None or comp is None or comp >= owners.size:
        return None
    return system.labels[int(owners[comp])]


def _sides(cb, t, x, modes, stol):
    values, used = cb.surfaces(float(t), x, modes)
    return np.where(used & (np.abs(values) > stol), np.sign(values), 0.0)


def _for_copy(held, agent):
    """An agent's entry of a guard's flat values (one per copy of its family, or one)."""
    return bool(held[agent.copy] if held.size > 1 else held[0])


def _urgent(system, cb, t, x, modes, k, found):
    """After the last jump at sample ``k``'s instant (state ``x``, ``modes``),
    no outgoing guard holds (tolerance 0): each violation is appended to
    ``found`` as `_Violations.add` arguments. Each edge's guard is
    evaluated once for the copies of a family in its source location."""
    x = cb._x(x)
    cache, held = {}, {}
    for i, ag in enumerate(system.agents):
        for e in ag.automaton.outgoing[modes[i]]:
            h = held.get(id(e))
            if h is None:
                h = held[id(e)] = cb.guard_values(e, t, x, 0.0, cache)
            if _for_copy(h, ag):
                found.append(_not_taken(t, ag.label, e, k))
                break


def _not_taken(t, label, edge, k):
    return ("guard", t, label, f"edge {edge.name!r} enabled at sample {k} but not taken "
                               "(urgent edges fire at the sample)")


# ---------------------------------------------------------------------------- continuous


def _check_urgency(system, trace, cb, band, viol):
    """Rule 7: no guard held beyond the zero band ``band`` at a sample of
    the flow (one not followed by a jump at its instant)."""
    t, x, modes = trace.t, trace.x, trace.modes
    n = t.size
    jumped = np.r_[t[1:] == t[:-1], False]
    last = n if trace.status == "finished" else n - 1
    for k in np.flatnonzero(~jumped[:last]):
        cache = {}
        for i, ag in enumerate(system.agents):
            for e in ag.automaton.outgoing[modes[k, i]]:
                if cb.guard(e, ag, t[k], np.array(x[k]), -band, cache):
                    viol.add(*_not_taken(t[k], ag.label, e, int(k)))
                    break


class _Continuous:
    """Rules 1, 2 and 6 over a continuous-time trace."""

    def __init__(self, system, trace, cb, sem, viol, factor, window, band, r_rtol, r_atol, owners):
        self.sys, self.tr, self.cb, self.sem, self.viol = system, trace, cb, sem, viol
        self.factor, self.window, self.band = float(factor), window, band
        self.r_rtol, self.r_atol = r_rtol, r_atol
        self.rtol, self.atol = float(sem["rtol"]), float(sem["atol"])
        self.owners = owners
        self.mode = sem.get("sliding", "filippov")
        self.width = float(sem.get("boundary_width") or 1e-3)
        self._kinks_of = {}           # (first, last sample) -> samples at a kink

    def _sliding_keys(self, modes, ta, tb):
        """(agent, slot) slid on over ``[ta, tb]`` by ``trace.sliding``."""
        keys = []
        for iv in self.tr.sliding:
            if iv.start <= ta and iv.end >= tb and tb > ta:
                i = self.sys.labels.index(iv.agent)
                names = self.sys.location(i, modes[i]).surface_names
                if iv.surface in names:
                    keys.append((i, names.index(iv.surface)))
                else:
                    self.viol.add("side", ta, iv.agent, f"sliding interval on {iv.surface!r}, not a surface of "
                                                        f"location {self.tr.location_names[i][modes[i]]!r}")
        return sorted(set(keys))

    def run(self):
        tr = self.tr
        t, j = tr.t, tr.j
        n = t.size
        slide_times = sorted({iv.start for iv in tr.sliding} | {iv.end for iv in tr.sliding})
        segs = []
        blocks = np.flatnonzero(np.r_[True, j[1:] != j[:-1]])
        bends = np.r_[blocks[1:], n] - 1
        ev_at = {}
        for ev in tr.events:
            ev_at.setdefault(int(ev.j), f"jump {ev.agent}:{ev.edge}")
        for a, b in zip(blocks, bends):
            cause = "start" if a == 0 else ev_at.get(int(j[a]), "jump")
            # cut at the sliding starts and ends inside the block
            cuts = [a]
            for k in range(a + 1, b):
                if _in_sorted(slide_times, t[k]):
                    cuts.append(k)
            cuts.append(b)
            for c0, c1 in zip(cuts[:-1], cuts[1:]):
                segs.extend(self._piece(c0, c1, cause))
                cause = "sliding"
            if a == b:
                segs.append(SegmentCheck(float(t[a]), float(t[a]), int(j[a]), 1, 0.0, float(t[a]), None, None,
                                         cause, ()))
        return segs

    def _piece(self, a, b, cause):
        """Samples ``a..b`` with one jump count and sliding set: cut at the
        crossing nodes (rule 2), then re-integrate each part (rule 1)."""
        tr, sys, cb = self.tr, self.sys, self.cb
        if b <= a:
            return []
        modes = np.array(tr.modes[a])
        sliding = self._sliding_keys(modes, float(tr.t[a]), float(tr.t[b]))
        slide_names = tuple(f"{sys.labels[i]}:{sys.location(i, modes[i]).surface_names[jj]}" for i, jj in sliding)
        if self.mode != "filippov":
            return [self._integrate(a, b, modes, {}, [], cause, slide_names)]
        vals = []
        used = None
        for k in range(a, b + 1):
            v, used = cb.surfaces(float(tr.t[k]), np.array(tr.x[k]), modes)
            vals.append(v)
        vals = np.array(vals)
        self._on_surfaces(a, b, vals, sliding)
        keys = [(i, jj) for i, jj in zip(*np.nonzero(used)) if (i, jj) not in sliding]
        sign = np.where(np.abs(vals) > self.band, np.sign(vals), 0.0)
        parts, start = [], a          # parts: (first, last, cause of the next part, skipped keys)
        side, last_zero = {}, {}

        def read(k, report, skip):
            """Update the held sides with sample ``k`` (not for the keys in
            ``skip``); the earliest cut it asks for, why, and the keys whose
            crossing node is the last sample on their old side."""
            cut, why, old_side = None, None, set()
            for key in keys:
                if key in skip:
                    continue
                sg = sign[k - a][key]
                if sg == 0.0:
                    last_zero[key] = k
                    continue
                if side.get(key, 0.0) in (0.0, sg):
                    # a crossing node lies after the last sample on the held side
                    side[key] = sg
                    last_zero.pop(key, None)
                    continue
                label = f"{sys.labels[key[0]]}:{sys.location(key[0], modes[key[0]]).surface_names[key[1]]}"
                c = last_zero.get(key)
                if c is None:
                    c = k - 1
                    if report and not self._jumped(k - 1, modes, key, sg):
                        self.viol.add("side", tr.t[k], sys.labels[key[0]],
                                      f"surface {label.split(':', 1)[1]!r} changed sign between "
                                      f"t={float(tr.t[k - 1])!r} (s={vals[k - 1 - a][key]:.3g}) and "
                                      f"t={float(tr.t[k])!r} (s={vals[k - a][key]:.3g}) without an "
                                      "integration stop on it")
                if cut is None or c < cut:
                    cut, why, old_side = c, f"crossing {label}", set()
                if c == cut and c == k - 1 and sign[c - a][key] != 0.0:
                    old_side.add(key)
            return cut, why, old_side

        # one pass over the samples; after a cut the new part is read again
        # from its first sample (the crossing node), without the keys whose
        # node is their last sample on the old side
        k, seen, skip = a, a - 1, set()
        while k <= b:
            cut, why, old_side = read(k, k > seen, skip if k == start else ())
            seen = max(seen, k)
            if cut is None or cut < start or (cut == start and old_side <= skip):
                k += 1
                continue
            if cut > start:
                parts.append((start, cut, why, skip))
                start, skip = cut, old_side
            else:
                skip = skip | old_side
            side.clear()
            last_zero.clear()
            k = start
        parts.append((start, b, None, skip))
        out = []
        part_cause = cause
        for s0, s1, next_cause, skipped in _zero_runs_cut(parts, sign, a, keys):
            sides = {}
            for key in keys:
                first = s0 + 1 if key in skipped else s0
                col = sign[first - a:s1 - a + 1, key[0], key[1]]
                nz = col[col != 0.0]
                sides[key] = float(nz[0]) if nz.size else 0.0
            out.append(self._integrate(s0, s1, modes, sides, sliding, part_cause, slide_names))
            part_cause = next_cause or "crossing"
        return out

    def _on_surfaces(self, a, b, vals, sliding):
        """Rule 6: every sample ``a..b`` of a sliding set lies on each
        surface slid on, in the zero band or within ``factor`` units of it
        (`_off_surface`; ``vals``: the surfaces at those samples), but for a
        function that jumps off zero at the last one (`_jumped_off`)."""
        tr, sys = self.tr, self.sys
        modes = tr.modes[a]
        for i, jj in sliding:
            name = sys.location(i, modes[i]).surface_names[jj]
            for k in np.flatnonzero(np.abs(vals[:, i, jj]) > self.band):
                if a + k == b and b > a and self._jumped_off(b, modes, (i, jj)):
                    continue
                units = self._off_surface(float(tr.t[a + k]), np.array(tr.x[a + k]), modes, (i, jj),
                                          vals[k, i, jj])
                if units <= self.factor:
                    continue
                self.viol.add("side", tr.t[a + k], sys.labels[i],
                              f"surface {name!r} slid on at s={vals[k, i, jj]:.3g}, {units:.3g} "
                              f"(atol + rtol |x|) from it > {self.factor:g} (a sliding motion lies on its "
                              "surface)")

    def _off_surface(self, t, x, modes, key, value):
        """How far ``(t, x)`` is from the surface ``key`` slid on (``value``:
        its function there), in units of rule 1: the nearest point of the
        linearised surface is ``x - s g / |g|^2`` (``g``, the gradient of
        ``s`` by central differences of step ``SURFACE_PROBE max(1,
        |x_i|)``), and the distance ``max_i |s g_i| / |g|^2 / (atol + rtol
        |x_i|)``."""
        g = np.empty(x.size)
        for c in range(x.size):
            h = SURFACE_PROBE * max(1.0, abs(x[c]))
            up, down = x.copy(), x.copy()
            up[c] += h
            down[c] -= h
            g[c] = (self.cb.surfaces(t, up, modes)[0][key] - self.cb.surfaces(t, down, modes)[0][key]) / (2 * h)
        norm2 = float(g @ g)
        if not np.isfinite(norm2) or norm2 == 0.0:
            return math.inf
        return float(np.max(np.abs(value * g / norm2) / (self.atol + self.rtol * np.abs(x))))

    def _jumped_off(self, k, modes, key):
        """Whether the motion is on surface ``key`` just before sample ``k``
        (in the zero band, or within ``factor`` units of it as in
        `_off_surface`): a function that jumped off zero at the sample (where
        the sliding motion on it ends), probed ``LOOKAHEAD * max(1, |t|)``
        back along the chord from sample ``k - 1``."""
        tr = self.tr
        t0, t1 = float(tr.t[k - 1]), float(tr.t[k])
        if t1 <= t0:
            return False
        h = min(LOOKAHEAD * max(1.0, abs(t1)), 0.5 * (t1 - t0))
        x1 = np.array(tr.x[k])
        back = x1 - (h / (t1 - t0)) * (x1 - np.array(tr.x[k - 1]))
        values, _ = self.cb.surfaces(t1 - h, back, modes)
        v = values[key]
        return bool(abs(v) <= self.band or self._off_surface(t1 - h, back, modes, key, v) <= self.factor)

    def _jumped(self, k, modes, key, new_side):
        """Whether surface ``key`` takes ``new_side`` just after sample ``k``: a
        surface function that jumps across zero there (the sample is the
        stop at the jump, on the old side), probed by a first-order step of
        ``LOOKAHEAD * max(1, |t|)`` with the sides of sample ``k``."""
        tr, cb = self.tr, self.cb
        t, x = float(tr.t[k]), np.array(tr.x[k])
        values, used = cb.surfaces(t, x, modes)
        sigma = np.where(used & (np.abs(values) > self.band), np.sign(values), 0.0)
        h = LOOKAHEAD * max(1.0, abs(t))
        ahead, _ = cb.surfaces(t + h, x + h * cb.rhs(t, x, modes, sigma), modes)
        return bool(np.sign(ahead[key]) == new_side)

    def _integrate(self, a, b, modes, sides, sliding, cause, slide_names):
        """Rule 1 over samples ``a..b``; unknown sides (0) are tried both ways."""
        tr = self.tr
        unknown = [key for key, v in sides.items() if v == 0.0]
        trials = [{}]
        if 0 < len(unknown) <= 3:
            trials = []
            for bits in range(2 ** len(unknown)):
                trials.append({key: (1.0 if bits >> n & 1 else -1.0) for n, key in enumerate(unknown)})
        elif unknown:
            trials = [{key: 1.0 for key in unknown}]
        best = None
        for trial in trials:
            sg = dict(sides)
            sg.update(trial)
            result = self._residuals(a, b, modes, sg, sliding)
            if best is None or result[0] < best[0]:
                best = result
        worst, wt, comp, bad = best
        agent = _owner(self.sys, self.owners, comp)
        for k, r, c in bad[:MAX_LISTED]:
            self.viol.add("residual", tr.t[k], _owner(self.sys, self.owners, c),
                          f"sample {k} (segment from t={float(tr.t[a])!r}, j={int(tr.j[a])}): residual {r:.3g} "
                          f"(atol + rtol |x|) > {self.factor:g} at x[{c}]")
        return SegmentCheck(float(tr.t[a]), float(tr.t[b]), int(tr.j[a]), int(b - a + 1), worst, wt, comp, agent,
                            cause, slide_names)

    def _rhs(self, modes, sigma, sliding):
        cb, sys = self.cb, self.sys
        if self.mode == "none" or self.mode == "boundary_layer":
            def f(t, x):
                values, used = cb.surfaces(t, x, modes)
                s = np.sign(values) if self.mode == "none" else np.clip(values / self.width, -1.0, 1.0)
                return cb.rhs(t, x, modes, np.where(used, s, 0.0))
            return f
        if not sliding:
            return lambda t, x: cb.rhs(t, x, modes, sigma)

        def raw(t, x, m, s):
            return cb.rhs(t, x, m, s)

        def f(t, x):
            return equivalent_sigma(sys, cb.p, raw, t, x, modes, sigma, sliding)[1]
        return f

    def _kink_samples(self, a, b, modes):
        """Samples strictly inside ``a..b`` where a declared kink of the
        agents' locations (``Location(kinks=...)``) sits in the zero band:
        the reference restarts there, as the engine did (rule 1)."""
        cached = self._kinks_of.get((a, b))
        if cached is not None:
            return cached
        tr, sys = self.tr, self.sys
        fns = [(ag.copy, sys.location(i, modes[i]).kinks) for i, ag in enumerate(sys.agents)
               if sys.location(i, modes[i]).kinks is not None]
        if not fns or b - a < 2:
            return np.zeros(0, dtype=int)
        out = []
        for k in range(a + 1, b):
            values = {}
            for copy, fn in fns:
                v = values.get(id(fn))
                if v is None:
                    v = values[id(fn)] = np.atleast_2d(np.asarray(fn(float(tr.t[k]), np.array(tr.x[k]), self.cb.p),
                                                                  dtype=float))
                if np.any(np.abs(v[copy if v.shape[0] > 1 else 0]) <= self.band):
                    out.append(k)
                    break
        # the same samples for every trial of sides of the segment
        self._kinks_of[(a, b)] = np.array(out, dtype=int)
        return self._kinks_of[(a, b)]

    def _residuals(self, a, b, modes, sides, sliding):
        tr = self.tr
        sigma = np.zeros((self.sys.n_agents, max(1, self.sys.n_slots)))
        for (i, jj), v in sides.items():
            sigma[i, jj] = v
        f = self._rhs(modes, sigma, sliding)
        step = (b - a) if not self.window else int(self.window)
        worst, wt, comp, bad = 0.0, float(tr.t[a]), None, []
        kinks = self._kink_samples(a, b, modes)
        w0 = a
        while w0 < b:
            w1 = min(b, w0 + step)
            # a window never spans a kink of the flow (the engine stops there)
            nk = np.searchsorted(kinks, w0, side="right")
            if nk < kinks.size:
                w1 = min(w1, int(kinks[nk]))
            ts = tr.t[w0:w1 + 1]
            if ts[-1] == ts[0]:
                w0 = w1
                continue
            # equal times in a window (none expected with one j): keep the first
            sol = None
            from scipy.integrate import solve_ivp   # loaded on first use (start-up time)
            try:
                sol = solve_ivp(f, (float(ts[0]), float(ts[-1])), np.array(tr.x[w0]), method="DOP853",
                                rtol=self.r_rtol, atol=self.r_atol, t_eval=np.unique(ts), dense_output=False)
            except (ValueError, ArithmeticError) as exc:
                bad.append((w0, math.inf, 0))
                self.viol.add("residual", tr.t[w0], None, f"reference integration failed: {exc}")
            if sol is not None and sol.status == 0:
                ref_t = sol.t
                scale = np.abs(tr.x[w0])
                for k in range(w0 + 1, w1 + 1):
                    n = int(np.searchsorted(ref_t, tr.t[k]))
                    scale = np.maximum(scale, np.abs(sol.y[:, n]))
                    r, c = _residual(tr.x[k], sol.y[:, n], scale, self.rtol, self.atol)
                    if r > worst:
                        worst, wt, comp = r, float(tr.t[k]), c
                    if r > self.factor:
                        bad.append((k, r, c))
            elif sol is not None:
                worst = math.inf
                bad.append((w1, math.inf, 0))
            w0 = w1
        return worst, wt, comp, bad


def _zero_runs_cut(parts, sign, a, keys):
    """Parts cut at every sample of every run of two or more samples where
    a surface sits in the zero band (rule 1): between two samples on the
    surface the motion may have been on either side (a crossing located at
    the first, a return or a sliding start at the second, a side corrected
    at a sample in between), which no sample tells, so the side of each
    piece between two of them is unknown and both are tried. The engine
    stores a sample at every stop, so a side changes only at a sample."""
    out = []
    for s0, s1, next_cause, skipped in parts:
        cuts = set()
        for key in keys:
            zero = sign[s0 - a:s1 - a + 1, key[0], key[1]] == 0.0
            k = 0
            while k < zero.size:
                if not zero[k]:
                    k += 1
                    continue
                r0 = k
                while k < zero.size and zero[k]:
                    k += 1
                if k - r0 >= 2:
                    cuts.update(c for c in range(s0 + r0, s0 + k) if s0 < c < s1)
        bounds = [s0] + sorted(cuts) + [s1]
        for n, (c0, c1) in enumerate(zip(bounds[:-1], bounds[1:])):
            last = n == len(bounds) - 2
            out.append((c0, c1, next_cause if last else "zero band", skipped if n == 0 else set()))
    return out


def _in_sorted(values, v):
    k = np.searchsorted(values, v)
    return k < len(values) and values[k] == v
