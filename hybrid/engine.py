"""Execution of a `System` under `Continuous` or `Sampled` semantics.

The drivers `simulate` and `simulate_batch` (in ``simulate.py``) validate the
input and call `run_continuous` (``continuous.py``) or `run_sampled`
(``sampled.py``), both importable from here. This module holds what the two
share, the record of one run (`_Run`: its samples, the urgent edges of
`_Run.fire`, its end), and the rules below with their constants; the rules
that end a run making no progress (Stalls, Idle stops, Side flips, Crawl,
Work budget, and the sliding exits) are the methods of one `Watchdog`
(``watchdog.py``), one method per rule, named as the rule. The rules:

- **Urgent edges.** At an instant, agents are swept in index order; each
  agent fires its enabled edge of highest priority (ties: declaration
  order), its reset is applied, and sweeps repeat until no edge is enabled.
  More than ``max_jumps_per_instant`` jumps at one instant end the run with
  status ``'instantaneous_loop'``.
- **Initial mode.** Guards true at ``t0`` are taken at once, by the same
  sweeps.
- **Crossings only.** In continuous time an atom is watched as an event of
  ``solve_ivp`` only while its agent is in the edge's source location, and an
  atom sitting at zero at the start of a segment (for instance right after a
  reset) is disarmed until it leaves zero: the event function reports the sign
  it takes just after the start, so a crossing inside ``(t0, t1]`` of the
  segment is needed to fire (the rule of Drake's simulator).
- **Stalls** (continuous, `Watchdog.stall`). An event function that stops the
  integration again without time passing (a tangency) must next cross a band
  of ``event_tol``; `MAX_STALLS` stops in a row without progress end the run
  as ``'stalled'``, naming the events.
- **Idle stops** (continuous, `Watchdog.idle_stop`). A stop that changes
  nothing (no edge fired, no surface side or sliding set changed), within the
  Zeno dwell of the previous stop, is idle. A surface event that keeps the
  side the motion was on (both sides' ``ds/dt`` point away from the crossing
  the root stands for) is a graze, or a root of the solver's interpolant that
  did not resolve the surface (one far steeper than the state's error control
  sees). When the same surface does it again at the next idle stop, the fresh
  initial step of the restart spans the unresolved stretch again: the next
  segment starts with the solver's step at that root instead. More than
  `MAX_IDLE_STOPS` idle stops in a row end the run as ``'stalled'`` naming the
  surface or atom and the time: a run that advances microseconds per stop ends
  instead of crawling.
- **Sliding** (``sliding='filippov'``). At a surface crossing both sides'
  ``ds/dt`` decide: crossing, or sliding with the equivalent ``sigma`` until
  it leaves ``[-1, 1]`` (itself an event, and read again at every segment
  start: a value that jumps out where the integration stopped for something
  else, another agent's crossing say, exits there,
  ``trace.stats['restart_exits']``; so is a surface slid on whose function
  is farther than ``SURFACE_JUMP * event_tol`` from zero there, which
  leaves on the side of its sign; and while sliding, each surface slid on
  is watched by ``SURFACE_JUMP * event_tol - |s|``: a state that leaves
  that band inside a segment, a surface function that jumps off zero or an
  equivalent flow that drifts off, ends the sliding there on the side of
  the sign of ``s``, ``trace.stats['off_surface_exits']``); after such an
  exit the motion
  continues on the side it left on and does not re-enter sliding at the same
  instant (`Watchdog.sliding_exit`, `Watchdog.just_exited`). A surface
  function that jumps across zero is crossed. The sliding vector field is
  Filippov's convex combination: its equivalent values clipped to
  ``[-1, 1]``, so the solver's stages beyond an exit see the flow of the
  side the motion leaves on (not an extrapolation that grows without bound
  where ``ds/dt`` stops depending on ``sigma``). The probes of the rates
  keep clear of the declared kinks of the probed locations
  (``hybrid/filippov.py``): a central difference across one mixes the rates
  of its two sides, differently for each side's flow.
- **Sides** (``sliding='filippov'``). A side is a fact, not an assumption:
  after every stop (crossing, sliding exit, failed sliding attempt, reset) the
  side of every surface farther than ``event_tol`` from zero that is not slid
  on is the sign of the surface; at zero it is decided by the side rates
  (where the motion goes), as at a crossing. While integrating, each such
  surface is also watched by its side function ``sigma_j s_j + SIDE_BAND
  event_tol``: should a side decided at the surface carry the state to the
  other side (an equivalent value outside ``[-1, 1]``, a tangent exit), the
  side becomes the sign of the surface where the state leaves the band. The
  trace counts the corrections (``stats['side_corrections']``).
- **Side flips** (`Watchdog.side_flip`). More than `MAX_SIDE_FLIPS` side
  corrections of one surface in a row, each within the Zeno dwell of the
  previous, end the run as ``'stalled'`` naming the surface: its side cannot
  be decided there.
- **Probes** (continuous). ``solve_ivp`` looks for events only by the
  signs of the event functions at its step nodes, and its step is set by
  the state's error control alone: a surface that is a steep function of a
  smooth state can cross zero and come back inside one step. Every watched
  surface, side function and guard atom is also evaluated, on the step's
  interpolant, at the sample times (``t_eval``) that fall strictly inside a
  step; the first sign change between two probes that the nodes did not see
  is located there (Brent's method on the interpolant) and handled as the
  solver's own event: no such crossing is missed at the resolution of the
  stored samples. A step that an event cuts short ends at the event, which
  the solver never compared with the step's last node: a function that did
  not fire and changed sign between them crossed first, and is located
  there the same way (a kink stop inside a steep surface's dip, say).
  Sliding exits (``1 - |sigma_eq|``, as smooth as the state, each
  evaluation a solve for the equivalent value) are left to the nodes.
- **Breaks** (continuous). A system's ``breaks(p)`` are instants where its
  flow jumps in time (an input held over intervals changes). The solver
  never steps over one: it stops there and restarts, and the stages of a
  piece that land on its closing break evaluate the flow `BREAK_LEFT`
  (relative) before it, the left limit of the held input, so each piece
  integrates one smooth flow.
- **Kinks** (continuous). The ``kinks`` of the current locations
  (``Location(kinks=...)``: where a flow is continuous but not smooth) are
  watched like surfaces; a stop at one changes nothing discrete (no jump,
  no side, not an idle stop) and the solver restarts there, so no step spans
  a kink (``trace.stats['kink_stops']``). At a stop for a kink, a time
  scale or a break where some guard holds (with ``event_tol``, as at an
  event) the urgent edges fire (predicate ``'kink'``, ``'scale'`` or
  ``'break'``): a guard that is the kink's function written otherwise (the
  formation's exit radius) crosses at the same root a few ulps later, and
  the restart would disarm it (Crossings only) with the edge enabled. A kink that stops it
  `KINK_REPEATS` times in a row within the Zeno dwell (a motion along it) is
  not watched until the dwell has passed.
- **Time scales** (continuous). The ``time_scale`` of the current
  locations (``Location(time_scale=...)``: how fast a flow may change near
  a singularity, rule 8 of ``hybrid/automaton.py``) bounds every solver
  step by `STEP_FRACTION` of the smallest scale at the segment's start
  that is longer than the segment's floor (`SCALE_FLOOR`: the time in
  which the flow, changing by twice its size, moves the state by that many
  units of tolerance). Each agent's scale is watched: where one falls below
  that smallest scale divided by `SCALE_RATIO` (or the floor), the smallest
  grows past `SCALE_RATIO` times it, or one below the floor rises past it,
  the solver stops with no discrete change and restarts under the bound of
  the new scale (``trace.stats['scale_stops']``), so the bound follows the
  scale in octaves. A scale below the floor is stepped over: its passage
  costs less than the floor's units, and resolving it drives the step into
  the singularity (Crawl). A run that ends ``'stalled'`` with a scale below
  the floor says so in its message, naming the agent and the scale.
- **Crawl** (continuous, `Watchdog.crawl`). More than ``max_crawl_evals``
  right-hand-side evaluations while simulated time advances by less than
  ``CRAWL_RTOL * max(1, |t|)`` end the run as ``'stalled'``, naming the
  sliding set: the solver's step collapsed (an equivalent control that jumps
  between evaluations, say, where a surface function is ill-conditioned), and
  the run would otherwise crawl for hours before the work budget ends it.
- **Work budget** (continuous, `Watchdog.work_budget`). More than
  ``max_nfev_per_second`` right-hand side evaluations per simulated second
  (after `NFEV_GRACE_S`) end the run as ``'solver_failed'``: a solver that
  crawls (huge gains, stiffness) ends instead of running for hours.
- **Batches** (sampled). Runs of one declaration advance together, one
  evaluation of each callback for all active runs at each sample (batched
  systems) or one per run (single-run callbacks): two strategies of one
  interface (``sampled._Callbacks``). A run that ends is compacted out; the
  others go on. A single run is a batch of one.
"""

import time as _time

import numpy as np

from .jsonio import to_jsonable
from .trace import Event, SlidingInterval, Trace
from .zeno import tail_estimate

__all__ = ["run_continuous", "run_sampled", "rk4_step", "integrate", "LOOKAHEAD", "STALL_RTOL", "MAX_STALLS",
           "MAX_IDLE_STOPS", "SURFACE_JUMP", "SIDE_BAND", "MAX_SIDE_FLIPS", "BREAK_LEFT", "ZENO_DWELL_FRACTION",
           "NFEV_GRACE_S", "AUTO_PROGRESS_AFTER_S", "CRAWL_RTOL", "STEP_FRACTION", "SCALE_FLOOR", "SCALE_RATIO"]


#: Relative step ``h = LOOKAHEAD * max(1, |t0|)`` of the first-order look-ahead
#: ``g(t0 + h, x0 + h f0)`` that tells the side an event function takes just
#: after a segment start: small against solver steps, large against the
#: round-off of ``t0``.
LOOKAHEAD = 1e-7
#: An integration stop that advances time by at most ``STALL_RTOL * max(1, |t|)``
#: made no progress: a few ulps of ``t``, the root finder returned the start.
STALL_RTOL = 1e-14
#: Stops in a row without time progress after which the run ends as
#: ``'stalled'``; a tangency needs one or two, a stuck event function never ends.
MAX_STALLS = 100
#: Stops in a row that change nothing, each within the Zeno dwell of the
#: previous one, after which the run ends as ``'stalled'``: an event function
#: whose roots are artefacts of the solver's interpolant (a surface far
#: steeper than the state's error control sees) stops again and again.
MAX_IDLE_STOPS = 100
#: A surface farther than ``SURFACE_JUMP * event_tol`` from zero at its own
#: event jumped across zero (a discontinuous surface function) instead of
#: crossing it: the root finder leaves a continuous crossing within ~event_tol.
SURFACE_JUMP = 1e3
#: Half-width of the band around a surface, in ``event_tol``, that the state
#: may cross on the side opposite to its flow's before the side invariant
#: fires: twice the band in which a surface counts as at zero, so that the
#: corrected side is the sign of a surface clearly away from zero.
SIDE_BAND = 2.0
#: Side corrections of one surface in a row, each within the Zeno dwell of
#: the previous one, after which the run ends as ``'stalled'`` naming the
#: surface: the flow of each side carries the state to the other side and
#: the surface admits no sliding motion (its side cannot be decided).
MAX_SIDE_FLIPS = 50
#: Relative distance before a break (``System(breaks=...)``) at which the
#: flow is evaluated for the stages of a piece that land on the break: the
#: left limit of an input held up to it. A system whose inputs jump at a
#: break must give the old value there (inputs held on intervals snap times
#: closer than this to a boundary at most).
BREAK_LEFT = 1e-8
#: Default ``zeno_dwell`` as a fraction of the time span: a geometric tail of
#: intervals shorter than this is an accumulation, not fast switching.
ZENO_DWELL_FRACTION = 1e-4
#: A kink that stopped the integration this many times in a row, each less
#: than the Zeno dwell after the previous, is not watched until the dwell has
#: passed (Kinks): the motion stays on it, and each restart would cost a
#: fresh initial step for no accuracy.
KINK_REPEATS = 3
#: Largest solver step as a fraction of the smallest declared time scale
#: (Time scales): a bearing that turns by O(1) over the scale gets at least
#: four steps, each sampling it at six stages, so the error estimate sees
#: the turn (a step across it, stages on either side, does not).
STEP_FRACTION = 0.25
#: Units of the solver's tolerance (``atol + rtol |x|``) that a passage
#: through a time scale shorter than the segment's floor may cost (Time
#: scales): the floor is the time in which the flow, changing by twice its
#: size at the segment's start, moves the state by this much. A passage
#: lasts about its scale, so stepping over one costs less than this (a tenth
#: of the solution check's bound, ``formation_model.SOLUTION_FACTOR``),
#: while resolving it drives the solver's step into the singularity, where
#: its error control collapses (Crawl).
SCALE_FLOOR = 100.0
#: Factor by which a declared time scale may shrink, or the smallest grow,
#: before the step bound is re-derived (Time scales): a restart costs a
#: fresh initial step, so the bound follows the scale in octaves; a scale
#: falling from 1 s to 1e-8 s costs 27 restarts.
SCALE_RATIO = 2.0
#: Relative span of simulated time of the crawl test: more than
#: ``Continuous.max_crawl_evals`` right-hand-side evaluations within
#: ``CRAWL_RTOL * max(1, |t|)`` end a run as ``'stalled'`` (the solver's step
#: collapsed; an event or a sliding entry costs some tens of evaluations).
CRAWL_RTOL = 1e-6
#: Simulated seconds of RHS evaluations allowed before the per-second budget
#: applies, so that the start (events, sliding decisions) is never cut.
NFEV_GRACE_S = 1.0
#: ``progress='auto'`` shows a bar once a simulation has lasted this long, s.
AUTO_PROGRESS_AFTER_S = 2.0
#: Samples between two progress updates of a sampled run (an update costs a
#: few microseconds; a sample of a small system costs about as much).
PROGRESS_EVERY = 50


class _NonFinite(Exception):
    pass


class _Stop(Exception):
    def __init__(self, status, message):
        super().__init__(message)
        self.status, self.message = status, message


class _Progress:
    """A tqdm bar over a known amount of work, with simulated time shown to
    four significant digits. ``mode`` True shows it at once, ``'auto'`` once
    the work has lasted `AUTO_PROGRESS_AFTER_S`."""

    def __init__(self, mode, total, unit, t0, t1):
        self.mode, self.total, self.unit = mode, total, unit
        self.t0, self.t1 = t0, t1
        self.bar = None
        self.done = 0
        self.start = _time.perf_counter()
        if mode is True:
            self._open()

    def _open(self):
        from tqdm.auto import tqdm
        self.bar = tqdm(total=self.total, unit=self.unit, desc="simulate", leave=False,
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix} [{elapsed}<{remaining}]")
        self.bar.update(self.done)

    def update(self, done, t, extra=""):
        if not self.mode:
            return
        step, self.done = done - self.done, done
        if self.bar is None:
            if self.mode != "auto" or _time.perf_counter() - self.start < AUTO_PROGRESS_AFTER_S:
                return
            self._open()
            step = 0
        self._postfix = f"t={t - self.t0:.4g}/{self.t1 - self.t0:.4g} s{extra}"
        self.bar.set_postfix_str(self._postfix, refresh=False)
        self.bar.update(step)

    def close(self):
        if self.bar is not None:
            # the last state once, whatever tqdm's refresh interval skipped
            self.bar.refresh()
            self.bar.close()


# ============================================================================ one run


class _Run:
    """Mutable record of one run: modes, jump count, samples, events,
    sliding intervals, counters and, once it ended, its status."""

    #: Store the state just before a jump (continuous: the sample at the
    #: event; sampled: that sample was stored as the regular sample).
    pre_jump_sample = True

    def __init__(self, system, params, semantics, t_span, modes):
        self.sys = system
        # A run-private copy: callbacks get a dict that nothing changes during
        # the run, so per-dict caches (the atoms' thresholds) stay valid, and a
        # caller's later edits of its own dict start a fresh cache.
        self.p = dict(params)
        self.sem = semantics
        self.t0, self.t1 = float(t_span[0]), float(t_span[1])
        self.modes = np.array(modes, dtype=np.int64)
        self.j = 0
        self.nfev = 0
        self.nstep = 0
        self.nevents = 0
        self.nprobed = 0
        self.nkinks = 0
        self.nscales = 0
        self.rec_t, self.rec_j, self.rec_x, self.rec_m = [], [], [], []
        self.events = []
        self.sliding = []
        self.slide_start = {}                 # (agent, slot) -> (start time, surface name)
        self.sigma = np.zeros((system.n_agents, max(1, system.n_slots)))
        self.side_corrections = 0             # sides set to the sign of their surface after a decision
        self.restart_exits = 0                # sliding exits found at a segment start (Sliding)
        self.off_surface_exits = 0            # sliding ended where the state left its surface (Sliding)
        self.agent_times = [[] for _ in range(system.n_agents)]
        self.agent_edges = [[] for _ in range(system.n_agents)]
        self.zeno = None
        self.status = None
        self.message = None

    def record(self, t, x):
        if (self.rec_t and self.rec_t[-1] == t and self.rec_j[-1] == self.j
                and np.array_equal(self.rec_x[-1], x)):
            return
        self.rec_t.append(t)
        self.rec_j.append(self.j)
        self.rec_x.append(np.array(x, dtype=float))
        self.rec_m.append(self.modes.copy())

    # -- discrete transitions ---------------------------------------------------

    def fire(self, t, x, tol, predicate, ev):
        """Apply urgent edges at instant ``t``; return the new state and the
        agents whose mode changed. ``ev`` evaluates guards and resets."""
        cap = self.sem.max_jumps_per_instant
        fired = []
        changed = set()
        label = predicate
        cache = ev.first_cache()
        candidates = ev.candidates(self.modes, t, x, tol, cache)
        while candidates:
            any_fired = False
            for i in candidates:
                e = ev.enabled(i, self.modes[i], t, x, tol, cache)
                if e is None:
                    continue
                ag = self.sys.agents[i]
                if not fired and self.pre_jump_sample:
                    self.record(t, x)
                if e.reset is not None:
                    xn = np.array(ev.reset(e, ag, t, x), dtype=float)
                    if xn.shape != x.shape:
                        raise ValueError(f"reset of edge {e.name!r}: returned shape {xn.shape}, "
                                         f"the state has shape {x.shape}")
                    if not np.all(np.isfinite(xn)):
                        raise _Stop("non_finite", f"reset of edge {e.name!r} of agent {ag.label!r} at "
                                    f"t={float(t)!r} produced a non-finite state")
                    x = xn
                    cache = {}
                self.modes[i] = ag.automaton.index(e.target)
                self.j += 1
                self.events.append(Event(float(t), self.j, ag.label, e.name, e.source, e.target, label))
                self.agent_times[i].append(float(t))
                self.agent_edges[i].append(e.name)
                self.record(t, x)
                fired.append(f"{ag.label}:{e.name}")
                changed.add(i)
                any_fired = True
                label = "cascade"
                if len(fired) > cap:
                    names = sorted(set(fired))
                    raise _Stop("instantaneous_loop",
                                f"more than {cap} jumps at t={float(t)!r} without time passing; "
                                f"edges in the loop: {', '.join(names)}")
            if not any_fired:
                break
            candidates = range(self.sys.n_agents)
        return x, changed

    # -- sliding intervals --------------------------------------------------------

    def open_slide(self, key, t):
        a, j = key
        name = self.sys.location(a, self.modes[a]).surface_names[j]
        self.slide_start[key] = (float(t), name)

    def close_slide(self, key, t_end):
        start, name = self.slide_start.pop(key)
        self.sliding.append(SlidingInterval(self.sys.agents[key[0]].label, name, start, float(t_end)))

    # -- Zeno -------------------------------------------------------------------------

    def check_zeno(self, agents, t_end):
        """Stop when an agent's event times shrink geometrically below the dwell."""
        tail = self.sem.zeno_tail
        dwell = self.sem.zeno_dwell or ZENO_DWELL_FRACTION * (self.t1 - self.t0)
        for i in agents:
            if np.unique(self.agent_times[i]).size < tail + 2:
                continue
            fit = tail_estimate(self.agent_times[i], tail)
            if fit is None or fit[2] >= dwell:
                continue
            t_z, r, last = fit
            edges = sorted(set(self.agent_edges[i][-tail:]))
            lab = self.sys.agents[i].label
            self.zeno = {"agent": lab, "edges": edges, "accumulation_time": t_z, "ratio": r}
            raise _Stop("zeno", f"agent {lab!r}: event times accumulate (edges {', '.join(edges)}; "
                        f"last interval {last:.3g} s, ratio {r:.4g}); estimated accumulation "
                        f"time {t_z:.10g} s; stopped at t={float(t_end)!r}")

    # -- result -------------------------------------------------------------------

    def end(self, status, message):
        self.status, self.message = status, message

    def trace(self, t, j, x, modes, wall):
        """The run's `Trace` from its stored samples."""
        t_last = t[-1] if len(t) else self.t0
        for key in sorted(self.slide_start):
            self.close_slide(key, t_last)
        sys = self.sys
        return Trace(t=t, j=j, x=x, modes=np.asarray(modes).reshape(-1, sys.n_agents),
                     agents=sys.labels, location_names=[ag.automaton.location_names for ag in sys.agents],
                     events=self.events, sliding=self.sliding,
                     stats={"nfev": self.nfev, "nstep": self.nstep, "nevents": self.nevents,
                            "probed_events": self.nprobed, "kink_stops": self.nkinks,
                            "scale_stops": self.nscales,
                            "njumps": self.j,
                            "side_corrections": self.side_corrections,
                            "restart_exits": self.restart_exits,
                            "off_surface_exits": self.off_surface_exits, "wall_time_s": wall},
                     params=to_jsonable(self.p), semantics=self.sem.to_dict(), status=self.status,
                     message=self.message, zeno_detected=self.zeno)

    def own_trace(self, wall):
        x = np.array(self.rec_x) if self.rec_x else np.zeros((0, 0))
        return self.trace(self.rec_t, self.rec_j, x, np.array(self.rec_m), wall)


class _DictEval:
    """Guards and resets of a run whose callbacks take one state ``(n_state,)``
    and the run's own parameter dict."""

    def __init__(self, system, p):
        self.sys, self.p = system, p

    def first_cache(self):
        return {}

    def candidates(self, modes, t, x, tol, cache):
        """Agents that may have an enabled edge, found with one vectorized
        guard evaluation per (automaton, location, edge)."""
        mask = np.zeros(self.sys.n_agents, dtype=bool)
        for occ in self.sys.occupancy(modes).locations:
            a, base = occ.automaton, occ.base
            for e in a.outgoing[occ.location]:
                h = e.guard.holds(t, x, self.p, tol, cache)
                mask[base:base + a.copies] |= occ.mask & h
        return np.flatnonzero(mask).tolist()

    def enabled(self, i, mode, t, x, tol, cache):
        ag = self.sys.agents[i]
        for e in ag.automaton.outgoing[mode]:
            h = e.guard.holds(t, x, self.p, tol, cache)
            if (np.ravel(h)[ag.copy] if np.ndim(h) else h):
                return e
        return None

    def reset(self, e, ag, t, x):
        return e.reset(t, x, self.p, ag.copy) if ag.automaton.copies > 1 else e.reset(t, x, self.p)


def __getattr__(name):
    # scipy.integrate (which loads scipy.special) is most of the start-up
    # time of the command line: imported at the first solver call
    if name == "solve_ivp":
        from scipy.integrate import solve_ivp
        globals()["solve_ivp"] = solve_ivp
        return solve_ivp
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def integrate(fun, t_span, y0, **kwargs):
    """``scipy.integrate.solve_ivp(fun, t_span, y0, **kwargs)``: the one
    call of the ODE solver, for both semantics (the continuous segments and
    an adaptive sampled plant), so that a test can substitute the solver in
    one place (``hybrid.engine.solve_ivp``, loaded on first use)."""
    solver = globals().get("solve_ivp") or __getattr__("solve_ivp")
    return solver(fun, t_span, y0, **kwargs)


# The two semantics, at the end: their modules import the shared run logic
# above, and `hybrid.engine` stays the one place their entry points and the
# rules' constants are imported from.
from .continuous import run_continuous  # noqa: E402
from .sampled import rk4_step, run_sampled  # noqa: E402
