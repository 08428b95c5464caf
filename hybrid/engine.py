"""Execution of a `System` under `Continuous` or `Sampled` semantics.

The drivers `simulate` and `simulate_batch` (in ``simulate.py``) validate the
input and call `run_continuous` or `run_sampled`. Discrete semantics shared by
both:

- **Urgent edges.** At an instant, agents are swept in index order; each
  agent fires its enabled edge of highest priority (ties: declaration
  order), its reset is applied, and sweeps repeat until no edge is enabled.
  More than ``max_jumps_per_instant`` jumps at one instant end the run with
  status ``'instantaneous_loop'``.
- **Initial mode.** Guards true at ``t0`` are taken at once, by the same
  sweeps.
- **Crossings only.** In continuous time an atom is watched as an event of
  ``solve_ivp`` only while its agent is in the edge's source location, and
  an atom sitting at zero at the start of a segment (for instance right after
  a reset) is disarmed until it leaves zero: the event function reports the
  sign it takes just after the start, so a crossing inside ``(t0, t1]`` of
  the segment is needed to fire (the rule of Drake's simulator). An event
  function that stops the integration again without time passing (a
  tangency) must next cross a band of ``event_tol``; `MAX_STALLS` stops in a
  row without progress end the run as ``'stalled'``, naming the events.
- **Idle stops.** A stop that changes nothing (no edge fired, no surface
  side or sliding set changed), within the Zeno dwell of the previous stop,
  is idle. A surface event that keeps the side the motion was on (both
  sides' ``ds/dt`` point away from the crossing the root stands for) is a
  graze, or a root of the solver's interpolant that did not resolve the
  surface (one far steeper than the state's error control sees). When the
  same surface does it again at the next idle stop, the fresh initial step
  of the restart spans the unresolved stretch again: the next segment starts
  with the solver's step at that root instead. More than `MAX_IDLE_STOPS`
  idle stops in a row end the run as ``'stalled'`` naming the surface or
  atom and the time: a run that advances microseconds per stop ends instead
  of crawling.
- **Sliding** (``sliding='filippov'``). At a surface crossing both sides'
  ``ds/dt`` decide: crossing, or sliding with the equivalent ``sigma`` until
  it leaves ``[-1, 1]`` (itself an event); after such an exit the motion
  continues on the side it left on and does not re-enter sliding at the same
  instant. A surface function that jumps across zero is crossed.
- **Sides** (``sliding='filippov'``). A side is a fact, not an assumption:
  after every stop (crossing, sliding exit, failed sliding attempt, reset)
  the side of every surface farther than ``event_tol`` from zero that is not
  slid on is the sign of the surface; at zero it is decided by the side
  rates (where the motion goes), as at a crossing. While integrating, each
  such surface is also watched by its side function ``sigma_j s_j +
  SIDE_BAND event_tol``: should a side decided at the surface carry the state
  to the other side (an equivalent value outside ``[-1, 1]``, a tangent
  exit), the side becomes the sign of the surface where the state leaves the
  band. More than `MAX_SIDE_FLIPS` such corrections of one surface in a row,
  each within the Zeno dwell of the previous, end the run as ``'stalled'``
  naming the surface: its side cannot be decided there. The trace counts
  the corrections (``stats['side_corrections']``).
- **Probes** (continuous). ``solve_ivp`` looks for events only by the
  signs of the event functions at its step nodes, and its step is set by
  the state's error control alone: a surface that is a steep function of a
  smooth state can cross zero and come back inside one step. Every watched
  function is also evaluated, on the step's interpolant, at the sample
  times (``t_eval``) that fall strictly inside a step; the first sign change
  between two probes that the nodes did not see is located there (Brent's
  method on the interpolant) and handled as the solver's own event. No
  crossing is missed at the resolution of the stored samples.
- **Breaks** (continuous). A system's ``breaks(p)`` are instants where its
  flow jumps in time (an input held over intervals changes). The solver
  never steps over one: it stops there and restarts, and the stages of a
  piece that land on its closing break evaluate the flow `BREAK_LEFT`
  (relative) before it, the left limit of the held input, so each piece
  integrates one smooth flow.
- **Crawl** (continuous). More than ``max_crawl_evals`` right-hand-side
  evaluations while simulated time advances by less than ``CRAWL_RTOL *
  max(1, |t|)`` end the run as ``'stalled'``, naming the sliding set: the
  solver's step collapsed (an equivalent control that jumps between
  evaluations, say, where a surface function is ill-conditioned), and the
  run would otherwise crawl for hours before the work budget ends it.
- **Work budget** (continuous). More than ``max_nfev_per_second`` right-hand
  side evaluations per simulated second (after `NFEV_GRACE_S`) end the run
  as ``'solver_failed'``: a solver that crawls (huge gains, stiffness) ends
  instead of running for hours.
- **Batches** (sampled). Runs of one declaration advance together, one
  evaluation of each callback for all active runs at each sample (batched
  systems) or one per run (single-run callbacks). A run that ends is
  compacted out; the others go on. A single run is a batch of one.
"""

import time as _time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .automaton import pick
from .batch import BatchParams
from .filippov import equivalent_sigma, probe_plan, side_rates
from .jsonio import to_jsonable
from .trace import Event, SlidingInterval, Trace
from .zeno import tail_estimate

__all__ = ["run_continuous", "run_sampled", "rk4_step", "LOOKAHEAD", "STALL_RTOL", "MAX_STALLS", "MAX_IDLE_STOPS",
           "SURFACE_JUMP", "SIDE_BAND", "MAX_SIDE_FLIPS", "BREAK_LEFT", "ZENO_DWELL_FRACTION", "NFEV_GRACE_S", "AUTO_PROGRESS_AFTER_S", "CRAWL_RTOL"]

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


@dataclass(frozen=True)
class _Watched:
    """One event function of a continuous-time segment.

    Attributes
    ----------
    kind : {'atom', 'surface', 'exit'}
        Guard atom crossing, discontinuity surface crossing, or the sliding
        weight leaving ``[-1, 1]``.
    agent : int
    slot : int or None
        Surface slot (surface and exit events).
    atom_name : str or None
        Text of the atom (atom events), used as the event's predicate.
    stall_key : tuple or None
        Identity of the function across segments, for the tangency rule.
    """

    kind: str
    agent: int
    slot: int | None = None
    atom_name: str | None = None
    stall_key: tuple | None = None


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
        self.rec_t, self.rec_j, self.rec_x, self.rec_m = [], [], [], []
        self.events = []
        self.sliding = []
        self.slide_start = {}                 # (agent, slot) -> (start time, surface name)
        self.sigma = np.zeros((system.n_agents, max(1, system.n_slots)))
        self.side_corrections = 0             # sides set to the sign of their surface after a decision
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
                     stats={"nfev": self.nfev, "nstep": self.nstep, "nevents": self.nevents, "probed_events": self.nprobed,
                            "njumps": self.j, "side_corrections": self.side_corrections,
                            "wall_time_s": wall},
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


# ============================================================================ continuous


class _Continuous:
    """Event-detecting integration of one run (``solve_ivp`` between events)."""

    def __init__(self, run, progress):
        self.r = run
        self.sys = run.sys
        self.sem = run.sem
        self.ev = _DictEval(run.sys, run.p)
        self.sliding = []                     # list of (agent, slot)
        self._exited = {}                     # (agent, slot) -> time of the last sliding exit
        self._stalled = set()                 # event keys that stopped again without progress
        self._kept = set()                    # (agent, slot) of this stop's surfaces that kept their side
        self._flips = {}                      # (agent, slot) -> (time, count) of side corrections in a row
        self._break = None                    # the break that ends the current piece, if any
        self._break_left = None               # the instant the flow is evaluated at for it
        self._dwell = self.sem.zeno_dwell or ZENO_DWELL_FRACTION * (run.t1 - run.t0)
        self._memo = None
        self._plan = (None, None)             # (modes bytes, sliding set) -> probe plan
        self.progress = _Progress(progress, run.t1 - run.t0, "s", run.t0, run.t1)
        budget = self.sem.max_nfev_per_second
        self._budget = None if budget is None else float(budget)
        self._max_crawl = self.sem.max_crawl_evals
        self._open_crawl(run.t0)

    def _open_crawl(self, t):
        # the crawl window: its start, its span in simulated time, the nfev at its start
        self._crawl = (t, CRAWL_RTOL * max(1.0, abs(t)), self.r.nfev)

    def _check_crawl(self, t):
        """End the run when the solver's steps collapsed (module docstring, Crawl)."""
        t0, span, n0 = self._crawl
        if t - t0 > span:
            self._open_crawl(t)
        elif self._max_crawl is not None and self.r.nfev - n0 > self._max_crawl:
            sliding = ", ".join(self._surface_label(a, j) for a, j in self.sliding)
            raise _Stop("stalled", f"the solver crawls: {self.r.nfev - n0} right-hand-side evaluations while "
                        f"simulated time advanced by less than {span:.3g} s, at "
                        f"t={float(t)!r} (sliding on: {sliding or 'nothing'}); the step size collapsed")

    def rhs_raw(self, t, x, modes, sigma):
        r = self.r
        r.nfev += 1
        self._check_crawl(t)
        if self._budget is not None and r.nfev > self._budget * (t - r.t0 + NFEV_GRACE_S):
            raise _Stop("solver_failed",
                        f"work budget exceeded: {r.nfev} right-hand-side evaluations by t={float(t)!r} "
                        f"(max_nfev_per_second={self._budget:g}); the solver crawls (stiff or "
                        "exploding dynamics, or huge gains)")
        dx = self.sys.rhs(t, x, r.p, modes, sigma)
        if dx.shape != x.shape:
            raise ValueError(f"flow: returned shape {dx.shape}, the state has shape {x.shape}")
        if not np.isfinite(dx).all():
            raise _NonFinite(f"non-finite derivative at t={float(t)!r}")
        return dx

    # sigma for the RHS under the chosen sliding treatment
    def rhs(self, t, x):
        if t == self._break:
            # the last stages of a piece that ends at a break: its left limit
            t = self._break_left
        r = self.r
        if self.sem.sliding in ("none", "boundary_layer") and self.sys.n_slots:
            sigma = self._smooth_sigma(t, x)
            return self.rhs_raw(t, x, r.modes, sigma)
        if self.sliding:
            return self._slide(t, x)[1]
        return self.rhs_raw(t, x, r.modes, r.sigma)

    def _smooth_sigma(self, t, x):
        values, used = self.sys.surface_matrix(t, x, self.r.p, self.r.modes)
        if self.sem.sliding == "none":
            return np.where(used, np.sign(values), 0.0)
        return np.where(used, np.clip(values / self.sem.boundary_width, -1.0, 1.0), 0.0)

    def _slide(self, t, x):
        m = self._memo
        if m is not None and m[0] == t and np.array_equal(m[1], x):
            return m[2], m[3]
        r = self.r
        # the probe plan depends on the modes and the sliding set only: kept
        # while both stay, which is most solver steps
        key = (r.modes.tobytes(), tuple(self.sliding))
        if self._plan[0] != key:
            self._plan = (key, probe_plan(self.sys, r.modes, self.sliding))
        seq, f, _ = equivalent_sigma(self.sys, r.p, self.rhs_raw, t, x, r.modes, r.sigma, self.sliding,
                                     plan=self._plan[1])
        self._memo = (t, x.copy(), seq, f)
        return seq, f

    # -- surfaces ----------------------------------------------------------------------

    def init_surfaces(self, t, x, agents):
        """Set sides of the surfaces of ``agents``' current locations; start
        sliding where the state sits on an attractive surface."""
        if self.sem.sliding != "filippov":
            return
        r = self.r
        values, used = self.sys.surface_matrix(t, x, r.p, r.modes)
        for i in agents:
            for key in [k for k in self.sliding if k[0] == i]:
                self._leave(key, t)
            r.sigma[i, :] = 0.0
            for jj in np.flatnonzero(used[i]):
                v = values[i, jj]
                if abs(v) > self.sem.event_tol:
                    r.sigma[i, jj] = np.sign(v)
                else:
                    self.decide(t, x, i, int(jj))

    def decide(self, t, x, i, jj):
        """At ``s = 0``: cross, or enter sliding when both sides point to the surface."""
        r = self.r
        up, down = side_rates(self.sys, r.p, self.rhs_raw, t, x, r.modes, r.sigma, i, jj)
        if self._exited.get((i, jj)) == t:
            # the motion has just left the sliding region here (sigma_eq reached
            # +-1): the side it left on is tangent, so sliding does not resume
            # at the same instant; it continues on that side
            return
        if up < 0 < down:
            self.sliding.append((i, jj))
            self._memo = None
            seq, _ = self._slide(t, x)
            out = [k for k, v in zip(self.sliding, seq) if abs(v) > 1.0 and k != (i, jj)]
            if out and abs(seq[-1]) <= 1.0:
                # the new surface slides, and the joint equivalent values of
                # surfaces slid on before leave [-1, 1]: those exit here, on
                # the side their value points to (as at an exit event)
                for key, v in zip(list(self.sliding), seq):
                    if key in out:
                        self._leave(key, t)
                        r.sigma[key] = float(np.sign(v))
                        self._exited[key] = t
                seq, _ = self._slide(t, x)
            if np.all(np.abs(seq) <= 1.0):
                r.open_slide((i, jj), t)
                r.sigma[i, jj] = float(seq[self.sliding.index((i, jj))])
                return
            self.sliding.remove((i, jj))
            self._memo = None
        # crossing (or a repelling surface): continue on the side the flow goes to
        r.sigma[i, jj] = 1.0 if (up >= 0 and down >= 0) or (up > 0 > down) else -1.0

    def _leave(self, key, t):
        self.sliding.remove(key)
        self._memo = None
        if key in self.r.slide_start:
            self.r.close_slide(key, t)

    # -- event functions ------------------------------------------------------------------

    def _disarmed(self, g, t0, x0, f0, key):
        """Wrap ``g`` so that its value at the segment start does not count
        when it sits at zero (right after a reset or a crossing) or when the
        function jumps there: the sign just after the start is used instead,
        so a crossing inside the segment is needed to stop again.

        A function that stopped the integration again without time passing
        (a tangency: the first-order look-ahead points the wrong way) is
        moved by ``event_tol`` to the side it starts on, so that it must
        cross that band to stop again; time then advances.
        """
        g0 = g(t0, x0)
        h = LOOKAHEAD * max(1.0, abs(t0))
        ahead = g(t0 + h, x0 + h * f0)
        if abs(g0) > self.sem.event_tol and np.sign(g0) == np.sign(ahead):
            return g
        if abs(g0) > self.sem.event_tol and key not in self._stalled:
            # off the surface, and the look-ahead lands beyond it: a crossing
            # nearer than the look-ahead (a side just corrected, say) keeps
            # its sign at half the interpolated distance and is watched as it
            # is; a function that jumps at t0 has changed sign already there
            h_near = h * abs(g0) / (abs(g0) + abs(ahead)) / 2.0
            if np.sign(g(t0 + h_near, x0 + h_near * f0)) == np.sign(g0):
                return g
        sentinel = ahead if ahead != 0 else 1.0
        if key in self._stalled:
            # the band puts the start on the side the motion goes to, also
            # when the function jumps right after a start beyond event_tol
            width = self.sem.event_tol + abs(g0)
            band = width if sentinel > 0 else -width
            return lambda t, y: g(t, y) + band

        def wrapped(t, y):
            return sentinel if t == t0 else g(t, y)
        return wrapped

    def events(self, t0, x0):
        """Event functions of the segment starting at ``(t0, x0)`` and their
        `_Watched` records, in the same order."""
        r, sys = self.r, self.sys
        f0 = self.rhs(t0, x0)
        fns, watched = [], []
        memos = {}
        for i, ag in enumerate(sys.agents):
            seen = set()
            for e in ag.automaton.outgoing[r.modes[i]]:
                for atom in e.guard.atoms():
                    if id(atom) in seen:
                        continue
                    seen.add(id(atom))
                    key = (i, id(atom))
                    g = _member(atom.violation, r.p, ag.copy, memos, id(atom))
                    fns.append(self._disarmed(g, t0, x0, f0, key))
                    watched.append(_Watched("atom", i, atom_name=str(atom), stall_key=key))
            if self.sem.sliding == "filippov":
                loc = ag.automaton.locations[r.modes[i]]
                band = SIDE_BAND * self.sem.event_tol
                for jj, s in enumerate(loc.surfaces):
                    if (i, jj) in self.sliding:
                        continue
                    g = _member(s, r.p, ag.copy, memos, id(s))
                    fns.append(self._disarmed(g, t0, x0, f0, (i, jj)))
                    watched.append(_Watched("surface", i, slot=jj, stall_key=(i, jj)))
                    # the side invariant (module docstring, Sides): positive
                    # while the state is on side sigma or within the band of
                    # the surface, so it is armed at every segment start
                    side = float(r.sigma[i, jj])
                    fns.append(_side_function(g, side, band))
                    watched.append(_Watched("side", i, slot=jj, stall_key=("side", i, jj)))
        for n, key in enumerate(self.sliding):
            def exit_fn(t, y, n=n):
                return 1.0 - abs(self._slide(t, y)[0][n])
            fns.append(exit_fn)
            watched.append(_Watched("exit", key[0], slot=key[1]))
        for fn, w in zip(fns, watched):
            fn.terminal = True
            # a side function fires only when the state leaves the band on the wrong side
            fn.direction = -1 if w.kind == "side" else 0
        return fns, watched

    # -- main loop ----------------------------------------------------------------------

    def run(self, x0, t_eval):
        r, sem = self.r, self.sem
        t, x = r.t0, np.array(x0, dtype=float)
        x, changed = r.fire(t, x, sem.event_tol, "initial", self.ev)
        self.init_surfaces(t, x, range(self.sys.n_agents))
        r.record(t, x)
        stalls = idle = 0
        first_step, kept = None, set()
        breaks = self._breaks()
        try:
            while t < r.t1:
                # the next instant where the flow jumps in time: the solver stops there
                nb = np.searchsorted(breaks, t, side="right")
                t_bound = min(r.t1, float(breaks[nb])) if nb < breaks.size else r.t1
                self._break = t_bound if t_bound < r.t1 else None
                self._break_left = t_bound - BREAK_LEFT * max(1.0, abs(t_bound))
                fns, watched = self.events(t, x)
                kwargs = dict(sem.solve_ivp_kwargs)
                if first_step is not None:
                    kwargs["first_step"] = min(first_step, kwargs.get("first_step", np.inf), t_bound - t)
                sol = solve_ivp(self.rhs, (t, t_bound), x, method=sem.method,
                                rtol=sem.rtol, atol=sem.atol, max_step=sem.max_step, events=fns or None,
                                dense_output=t_eval is not None, **kwargs)
                r.nstep += max(0, sol.t.size - 1)
                if sol.status == -1:
                    raise _Stop("solver_failed", f"solve_ivp failed at t={float(sol.t[-1])!r}: {sol.message}")
                missed = _probe(sol, t, fns, t_eval)
                if missed is None:
                    t_new, x_new = float(sol.t[-1]), sol.y[:, -1].copy()
                    fired = [n for n, te in enumerate(sol.t_events) if te.size] if sol.status == 1 else []
                else:
                    t_new, fired = missed
                    x_new = sol.sol(t_new)
                    r.nprobed += 1
                self._store(sol, t, t_eval, t_new, x_new)
                self.progress.update(t_new - r.t0, t_new, f", nfev={r.nfev}")
                if not fired:
                    if t_bound >= r.t1:
                        return
                    # a break of the flow in time: restart there, nothing discrete changes
                    t, x, first_step = t_new, x_new, None
                    continue
                r.nevents += 1
                hit = [watched[n] for n in fired]
                stalls = self._count_stall(stalls, t, t_new, hit)
                before = self._discrete_state()
                self._kept = set()
                t_prev, t, x = t, t_new, x_new
                self._on_events(t, x, hit, watched)
                x = self._fire_edges(t, x, hit)
                self.assert_sides(t, x)
                is_idle = self._discrete_state() == before and t - t_prev < self._dwell
                idle = self._count_idle(idle, is_idle, t, hit)
                # the same surface kept its side at two idle stops in a row:
                # the restart goes on with the solver's step at the root (from
                # its last node), not a fresh initial step over the stretch
                # it did not resolve
                last = float(sol.t[-1] - sol.t[-2]) if sol.t.size > 1 else 0.0
                first_step = last if is_idle and kept & self._kept and last > 0.0 else None
                kept = self._kept if is_idle else set()
        finally:
            self.progress.close()

    def _breaks(self):
        """The system's breaks inside the time span, sorted (``System(breaks=...)``)."""
        r = self.r
        if self.sys.breaks is None:
            return np.zeros(0)
        b = np.asarray(self.sys.breaks(r.p), dtype=float).ravel()
        if b.size and not np.all(np.isfinite(b)):
            raise ValueError("System breaks: returned a non-finite time")
        return np.unique(b[(b > r.t0) & (b < r.t1)])

    def _discrete_state(self):
        """What a stop may change: jump count, surface sides, sliding set."""
        return self.r.j, self.r.sigma.tobytes(), tuple(self.sliding)

    def _surface_name(self, agent, slot):
        """Name of surface ``slot`` of ``agent``'s current location."""
        return self.sys.location(agent, self.r.modes[agent]).surface_names[slot]

    def _surface_label(self, agent, slot):
        """``label:surface`` of one surface of an agent's current location."""
        return f"{self.sys.agents[agent].label}:{self._surface_name(agent, slot)}"

    def _names(self, hit):
        """``label:kind name`` of the watched functions of a stop, sorted."""
        out = set()
        for w in hit:
            name = w.atom_name
            if name is None and w.slot is not None:
                name = self._surface_name(w.agent, w.slot)
            out.add(f"{self.sys.agents[w.agent].label}:{w.kind}" + (f" {name}" if name else ""))
        return sorted(out)

    def _count_idle(self, idle, is_idle, t, hit):
        """Idle stops in a row (see the module docstring); too many end the run."""
        idle = idle + 1 if is_idle else 0
        if idle > MAX_IDLE_STOPS:
            raise _Stop("stalled", f"no progress: {MAX_IDLE_STOPS} events in a row changed nothing (no edge, "
                        f"surface side or sliding set), each less than {self._dwell:.3g} s after the "
                        f"previous one, up to t={float(t)!r} (last: {', '.join(self._names(hit))}); the solver "
                        "cannot resolve these event functions here (a surface or guard far steeper than "
                        "the state's error control sees, or chattering)")
        return idle

    def _count_stall(self, stalls, t, t_new, hit):
        """Stops in a row without time progress; too many end the run."""
        stalled = t_new - t <= STALL_RTOL * max(1.0, abs(t))
        if not stalled:
            self._stalled.clear()
            return 0
        self._stalled.update(w.stall_key for w in hit if w.stall_key is not None)
        stalls += 1
        if stalls > MAX_STALLS:
            raise _Stop("stalled", f"no time progress: {MAX_STALLS} events in a row at t={float(t_new)!r} "
                        f"(last: {', '.join(self._names(hit))})")
        return stalls

    def _on_events(self, t, x, hit, watched):
        """Surface crossings and sliding exits found at ``(t, x)``.

        ``solve_ivp`` reports only the first terminal event of a step, so
        other watched surfaces that cross at the same instant (up to
        ``event_tol``, the rule of `init_surfaces`) are decided here too;
        otherwise they would be left behind on the side they came from.
        """
        for w in hit:
            if w.kind == "surface":
                self._on_surface(t, x, w.agent, w.slot)
            elif w.kind == "exit":
                self._on_exit(t, x, w.agent, w.slot)
            elif w.kind == "side":
                self._on_side(t, x, w.agent, w.slot)
        if not any(w.kind == "surface" for w in hit):
            return
        r = self.r
        done = {(w.agent, w.slot) for w in hit if w.kind == "surface"}
        others = [w for w in watched if w.kind == "surface" and (w.agent, w.slot) not in done]
        if not others:
            return
        values, _ = self.sys.surface_matrix(t, x, r.p, r.modes)
        for w in others:
            if (w.agent, w.slot) not in self.sliding and abs(values[w.agent, w.slot]) <= self.sem.event_tol:
                self.decide(t, x, w.agent, w.slot)

    def _on_surface(self, t, x, i, jj):
        r = self.r
        side = r.sigma[i, jj]
        v = self.sys.surface_values(t, x, r.p, i, r.modes[i])[jj]
        if abs(v) > self.sem.event_tol * SURFACE_JUMP:
            # the surface function jumped across zero: no sliding decision,
            # take the side it jumped to
            h = LOOKAHEAD * max(1.0, abs(t))
            ahead = self.sys.surface_values(t + h, x + h * self.rhs(t, x), r.p, i, r.modes[i])[jj]
            r.sigma[i, jj] = 1.0 if ahead >= 0 else -1.0
        else:
            self.decide(t, x, i, jj)
        if (i, jj) not in self.sliding and r.sigma[i, jj] == side:
            # no crossing where a root was located: a graze, or the solver's
            # interpolant did not resolve this surface (module docstring)
            self._kept.add((i, jj))

    def _on_side(self, t, x, i, jj):
        """The state left the band of a surface on the side opposite to the
        one its flow uses (a side decided at the surface was not where the
        motion went): the side becomes the sign of the surface, a fact."""
        r = self.r
        # the sign just after t: where the state leaves the band, and beyond
        # a surface function that jumps there
        h = LOOKAHEAD * max(1.0, abs(t))
        ahead = self.sys.surface_values(t + h, x + h * self.rhs(t, x), r.p, i, r.modes[i])[jj]
        r.sigma[i, jj] = 1.0 if ahead > 0 else -1.0
        r.side_corrections += 1
        key = (i, jj)
        last = self._flips.get(key)
        count = last[1] + 1 if last is not None and t - last[0] < self._dwell else 1
        self._flips[key] = (t, count)
        if count > MAX_SIDE_FLIPS:
            raise _Stop("stalled", f"the side of surface {self._surface_label(i, jj)} cannot be decided at "
                        f"t={float(t)!r}: {MAX_SIDE_FLIPS} times in a row the flow of each side carried "
                        "the state to the other side, and the equivalent value of sliding is not in "
                        "[-1, 1] (the flow inside the sliding region differs from its limits on the sides)")

    def assert_sides(self, t, x):
        """Set the side of every surface away from zero (``|s| > event_tol``)
        that is not slid on to the sign of the surface (the side invariant,
        module docstring): after exits, failed sliding attempts, resets and
        every other stop, a side is a fact, not an assumption."""
        if self.sem.sliding != "filippov" or not self.sys.n_slots:
            return
        r = self.r
        values, used = self.sys.surface_matrix(t, x, r.p, r.modes)
        away = used & (np.abs(values) > self.sem.event_tol)
        for i, jj in self.sliding:
            away[i, jj] = False
        wrong = away & (np.sign(values) != r.sigma)
        if wrong.any():
            r.side_corrections += int(wrong.sum())
            r.sigma[wrong] = np.sign(values[wrong])

    def _on_exit(self, t, x, i, jj):
        r = self.r
        seq = self._slide(t, x)[0][self.sliding.index((i, jj))]
        self._leave((i, jj), t)
        r.sigma[i, jj] = float(np.sign(seq)) or 1.0
        self._exited[(i, jj)] = t

    def _fire_edges(self, t, x, hit):
        """Guard atoms: urgent edges, then the surfaces of changed locations."""
        r = self.r
        atoms = [w for w in hit if w.kind == "atom"]
        x_before = x
        x, changed = r.fire(t, x, self.sem.event_tol, atoms[0].atom_name if atoms else "surface", self.ev)
        if changed:
            reset = not np.array_equal(x_before, x)
            self.init_surfaces(t, x, range(self.sys.n_agents) if reset else sorted(changed))
            r.check_zeno(changed, t)
        return x

    def _store(self, sol, t_start, t_eval, t_end, x_end):
        """Record the samples of ``sol`` in ``(t_start, t_end)`` and the end
        state (``t_end`` is the solver's last node, or a probed event before it)."""
        r = self.r
        if t_eval is None:
            for tt, yy in zip(sol.t[1:], sol.y.T[1:]):
                r.record(float(tt), yy)
            return
        inside = t_eval[(t_eval > t_start) & (t_eval < t_end)]
        for tt in inside:
            r.record(float(tt), sol.sol(tt))
        r.record(t_end, x_end)


def _probe(sol, t_start, fns, t_eval):
    """The first event of ``fns`` that the solver's nodes did not see (module
    docstring, Probes).

    Parameters
    ----------
    sol : OdeResult
        A ``solve_ivp`` result with its dense output.
    t_start : float
        Start of the integration (the functions are disarmed there).
    fns : list of callable
        The segment's event functions, with ``direction`` as ``solve_ivp``
        reads it.
    t_eval : ndarray or None
        Sample times; probes are those strictly inside a solver step.

    Returns
    -------
    (t, [n]) or None
        The located instant and the index of the function that fires there,
        or None when every sign change is at a node (then ``sol``'s own
        event, if any, stands).
    """
    if t_eval is None or not fns or sol.t.size < 2:
        return None
    nodes = sol.t
    t_end = float(nodes[-1])
    probes = t_eval[(t_eval > t_start) & (t_eval < t_end)]
    probes = probes[~np.isin(probes, nodes)]
    if probes.size == 0:
        return None
    # each probe with the nodes of its step: the pairs the solver never compared
    step = np.searchsorted(nodes, probes)
    steps = np.unique(step)
    ts = np.union1d(probes, np.concatenate([nodes[steps - 1], nodes[steps]]))
    ys = sol.sol(ts)
    # a pair of consecutive points inside one step with a probe among them;
    # (node, node) pairs were compared by the solver itself
    inner = ~np.isin(ts, nodes)
    same_step = np.searchsorted(nodes, ts[:-1], side="right") >= np.searchsorted(nodes, ts[1:], side="left")
    unseen = same_step & (inner[:-1] | inner[1:])
    best = None
    for n, fn in enumerate(fns):
        g = np.array([fn(float(tt), ys[:, k]) for k, tt in enumerate(ts)])
        up = (g[:-1] <= 0) & (g[1:] >= 0)
        down = (g[:-1] >= 0) & (g[1:] <= 0)
        mask = {1: up, -1: down}.get(fn.direction, up | down)
        cand = np.flatnonzero(mask & unseen & (g[:-1] != 0))
        if cand.size == 0:
            continue
        k = int(cand[0])
        a, b = float(ts[k]), float(ts[k + 1])
        if best is not None and a >= best[0]:
            continue
        root = _brent(fn, sol.sol, a, b)
        if root < t_end and (best is None or root < best[0]):
            best = (root, [n])
    return best


def _brent(fn, interp, a, b):
    """Root of ``fn(t, interp(t))`` in ``[a, b]`` (a sign change there), to
    the precision ``solve_ivp`` locates its own events with."""
    if fn(b, interp(b)) == 0.0:
        return b
    return brentq(lambda tt: fn(tt, interp(tt)), a, b, xtol=4 * np.finfo(float).eps)


def _side_function(g, side, band):
    """``side * s(t, y) + band``: negative once surface ``s`` is farther than
    ``band`` from zero on the side opposite to ``side`` (the side invariant)."""
    def fn(t, y):
        return side * g(t, y) + band
    return fn


def _member(fn, p, k, memos, key):
    """Scalar event function ``(t, y) -> fn(t, y, p)[k]`` with a one-entry memo
    shared (through ``memos[key]``) by the copies of a family, so that they
    share one vectorized evaluation per (t, y)."""
    memo = memos.setdefault(key, [None, None, None])

    def g(t, y):
        if memo[0] == t and memo[1] is not None and np.array_equal(memo[1], y):
            v = memo[2]
        else:
            v = fn(t, y, p)
            memo[0], memo[1], memo[2] = t, np.array(y, copy=True), v
        return pick(v, k)
    return g


def run_continuous(system, x0, modes0, t_span, params, semantics, t_eval, progress):
    """Run one continuous-time simulation and return its `Trace` (a failed
    run returns its trace up to the failure; only bad declarations raise)."""
    r = _Run(system, params, semantics, t_span, modes0)
    engine = _Continuous(r, progress)
    start = _time.perf_counter()
    r.end("finished", f"reached t={r.t1!r}")
    try:
        engine.run(x0, t_eval)
    except _Stop as stop:
        r.end(stop.status, stop.message)
    except _NonFinite as exc:
        r.end("non_finite", str(exc))
    return r.own_trace(_time.perf_counter() - start)


# ============================================================================ sampled


class _SampledRun(_Run):
    """A run of a sampled batch: regular samples live in the batch's buffers;
    the run keeps the extra samples of its jumps, each after regular sample
    ``after[n]``."""

    pre_jump_sample = False

    def __init__(self, *args):
        super().__init__(*args)
        self.k = 0              # index of the current regular sample
        self.after = []
        self.n_regular = 0      # regular samples stored

    def record(self, t, x):
        self.rec_t.append(t)
        self.rec_j.append(self.j)
        self.rec_x.append(np.array(x, dtype=float))
        self.rec_m.append(self.modes.copy())
        self.after.append(self.k)


class _RowEval:
    """Guards and resets of run ``b`` of a batched system: callbacks get the
    run's state as a batch of one ``(1, n_state)`` and its `BatchParams`.
    The first sweep reuses the batch's function values at this sample."""

    def __init__(self, system, P1, prefill):
        self.sys, self.P1 = system, P1
        self._prefill = prefill
        self._x, self._x1 = None, None

    def first_cache(self):
        cache, self._prefill = self._prefill, {}
        return cache

    def _row(self, x):
        if self._x is not x:
            self._x, self._x1 = x, x[None, :]
        return self._x1

    def _truth(self, e, copies, t, x, tol, cache):
        x1 = self._row(x)
        return e.guard.truth(lambda atom: _batch_violation(atom, t, x1, self.P1, cache, copies), tol)[0]

    def candidates(self, modes, t, x, tol, cache):
        mask = np.zeros(self.sys.n_agents, dtype=bool)
        for occ in self.sys.occupancy(modes).locations:
            a, base = occ.automaton, occ.base
            for e in a.outgoing[occ.location]:
                mask[base:base + a.copies] |= occ.mask & self._truth(e, a.copies, t, x, tol, cache)
        return np.flatnonzero(mask).tolist()

    def enabled(self, i, mode, t, x, tol, cache):
        ag = self.sys.agents[i]
        for e in ag.automaton.outgoing[mode]:
            if self._truth(e, ag.automaton.copies, t, x, tol, cache)[ag.copy]:
                return e
        return None

    def reset(self, e, ag, t, x):
        x1 = self._row(x)
        out = e.reset(t, x1, self.P1, ag.copy) if ag.automaton.copies > 1 else e.reset(t, x1, self.P1)
        out = np.asarray(out, dtype=float)
        if out.shape != x1.shape:
            raise ValueError(f"reset of edge {e.name!r} (batched): returned shape {out.shape}, "
                             f"the batch of states has shape {x1.shape}")
        return out[0]


def _batch_violation(atom, t, X, P, cache, copies):
    """Violation ``g`` of an atom for a batch: shape ``(m, copies)``.

    The function's value is cached by function (a hysteresis pair shares
    it), the violation by atom (edges sharing an atom, sweeps after a jump);
    a 1-D level is per copy for a family and per run otherwise. Both are
    arrays over the runs, so a run's rows of a batch cache are its own cache.
    """
    gkey = ("g", id(atom))
    g = cache.get(gkey)
    if g is not None:
        return g
    key = id(atom.fn)
    val = cache.get(key)
    if val is None:
        val = cache[key] = np.asarray(atom.fn(t, X, P), dtype=float)
    m = X.shape[0]
    val = val.reshape(m, copies)
    lev = atom.level_value(P)
    if np.ndim(lev) == 1:
        if copies == 1:
            lev = np.reshape(lev, (m, 1))
        elif lev.shape[0] != copies:
            raise ValueError(f"level of atom {atom}: shape {lev.shape} for a family of {copies} "
                             "copies; a per-run level has shape (m, 1) or (m, copies), a per-copy "
                             "level (copies,)")
    g = cache[gkey] = val - lev if atom.sense == "below" else lev - val
    return g


class _BatchedCallbacks:
    """Evaluation over the active runs of a ``System(batched=True)``."""

    def __init__(self, system):
        self.sys = system
        self.P = None

    def start(self, runs, index):
        self.P = BatchParams([r.p for r in runs], index)
        self._P1 = {}

    def candidates(self, t, X, M, tol, cache):
        """Boolean ``(m,)``: runs in which some agent may have an enabled edge."""
        sys, P = self.sys, self.P
        mask = np.zeros(X.shape[0], dtype=bool)
        base = 0
        for a in sys.automata:
            Ma = M[:, base:base + a.copies]
            for li in range(len(a.locations)):
                if not a.outgoing[li]:
                    continue
                here = Ma == li
                if not here.any():
                    continue
                for e in a.outgoing[li]:
                    h = e.guard.truth(
                        lambda atom: _batch_violation(atom, t, X, P, cache, a.copies), tol)
                    mask |= (here & h).any(axis=1)
            base += a.copies
        return mask

    def row_eval(self, row, cache):
        P1 = self._P1.get(row)
        if P1 is None:
            P1 = self._P1[row] = self.P.take([row])
        prefill = {key: val[row:row + 1] for key, val in cache.items()}
        return _RowEval(self.sys, P1, prefill)

    def sigma(self, t, X, M, surface_tol):
        sys, P = self.sys, self.P
        m = X.shape[0]
        shape = (m, sys.n_agents, max(1, sys.n_slots))
        given = sys.surfaces is not None
        values = sys.checked_surfaces(t, X, P, M, shape) if given else np.zeros(shape)
        used = np.zeros(shape, dtype=bool)
        base = 0
        for a in sys.automata:
            c = a.copies
            Ma = M[:, base:base + c]
            for li, loc in enumerate(a.locations):
                if not loc.surfaces:
                    continue
                here = Ma == li
                if not here.any():
                    continue
                used[:, base:base + c, :len(loc.surfaces)] |= here[:, :, None]
                if given:
                    continue
                for j, s in enumerate(loc.surfaces):
                    v = np.asarray(s(t, X, P), dtype=float).reshape(m, c)
                    values[:, base:base + c, j] = np.where(here, v, values[:, base:base + c, j])
            base += c
        on = np.abs(values) <= surface_tol
        return np.where(used & ~on, np.sign(values), 0.0)

    def control(self, t, X, M, S):
        return self.sys.control(t, X, self.P, M, S) if self.sys.control is not None else None

    def plant_fn(self, X, M, U, S):
        """``f(t, x) -> dx`` over the batch for one sampling interval."""
        sys, P = self.sys, self.P
        if sys.control is not None:
            return lambda t, xx: np.asarray(sys.plant(t, xx, P, M, U), dtype=float)
        return lambda t, xx: np.asarray(sys.flow(t, xx, P, M, S), dtype=float)

    def step_fn(self, X, M, U):
        """``step(t, h, x) -> x(t + h)`` from the system's ``plant_step``, or None."""
        sys, P = self.sys, self.P
        if sys.plant_step is None:
            return None
        return lambda t, h, xx: np.asarray(sys.plant_step(t, h, xx, P, M, U), dtype=float)


class _PerRunCallbacks:
    """Evaluation over the active runs of a system with single-run callbacks:
    each callback once per run, on the run's row of the batch and its dict."""

    def __init__(self, system):
        self.sys = system

    def start(self, runs, index):
        self.runs = list(runs)
        self.evals = [_DictEval(self.sys, r.p) for r in self.runs]
        self._X, self._rows = None, None

    def rows(self, X):
        # the same row objects for every callback at one batch state, so that
        # models recognising a point by its array's identity share their work
        if self._X is not X:
            self._X, self._rows = X, list(X)
        return self._rows

    def sigma(self, t, X, M, surface_tol):
        sys = self.sys
        if not sys.n_slots:
            return np.zeros((X.shape[0], sys.n_agents, 1))
        out = None
        for b, (x, r) in enumerate(zip(self.rows(X), self.runs)):
            values, used = sys.surface_matrix(t, x, r.p, M[b])
            on = np.abs(values) <= surface_tol
            sg = np.where(used & ~on, np.sign(values), 0.0)
            if X.shape[0] == 1:
                return sg[None]
            if out is None:
                out = np.empty((X.shape[0],) + sg.shape)
            out[b] = sg
        return out

    def control(self, t, X, M, S):
        if not self.sys.has_control():
            return None
        return [self.sys.compute_control(t, x, r.p, M[b], S[b])
                for b, (x, r) in enumerate(zip(self.rows(X), self.runs))]

    def plant_fn(self, X, M, U, S):
        """``f(t, x) -> dx`` over the batch for one sampling interval (the
        held ``M``, ``U``, ``S``); at ``X`` itself the runs get the rows the
        control got."""
        compute = self.sys.compute_plant
        if X.shape[0] == 1:
            # a single run: no per-row loop, its derivative as a (1, n_state) view
            p, m0, u0, s0, first = self.runs[0].p, M[0], None if U is None else U[0], S[0], self.rows(X)[0]

            def one(t, xx):
                return compute(t, first if xx is X else xx[0], p, m0, u0, s0)[None]
            return one
        runs = self.runs

        def many(t, xx):
            out = np.empty_like(xx)
            for b, (x, r) in enumerate(zip(self.rows(xx), runs)):
                out[b] = compute(t, x, r.p, M[b], None if U is None else U[b], S[b])
            return out
        return many

    def step_fn(self, X, M, U):
        """``step(t, h, x) -> x(t + h)`` from the system's ``plant_step``, or None."""
        plant_step = self.sys.plant_step
        if plant_step is None:
            return None
        runs = self.runs
        if X.shape[0] == 1:
            # a single run: its step as a (1, n_state) view, no per-row loop
            p, m0, u0 = runs[0].p, M[0], None if U is None else U[0]
            return lambda t, h, xx: np.asarray(plant_step(t, h, xx[0], p, m0, u0), dtype=float)[None]

        def step(t, h, xx):
            out = np.empty_like(xx)
            for b, r in enumerate(runs):
                out[b] = plant_step(t, h, xx[b], r.p, M[b], None if U is None else U[b])
            return out
        return step

    def plant_row(self, row, t, x, M, U, S):
        """``dx/dt`` of the run at ``row`` alone, at a state ``(n_state,)``."""
        return self.sys.compute_plant(t, x, self.runs[row].p, M[row], None if U is None else U[row], S[row])


class _SampledBatch:
    """Zero-order-hold simulation of a batch of runs, one sample at a time.

    Regular samples ``k = 0..n`` of every run are written into the buffers
    ``(B, n + 1, ...)``; a run that ends is compacted out of the active rows.
    """

    def __init__(self, system, runs, semantics, progress):
        self.sys, self.runs, self.sem = system, runs, semantics
        self.cb = _BatchedCallbacks(system) if system.batched else _PerRunCallbacks(system)
        r0 = runs[0]
        self.n = semantics.n_samples((r0.t0, r0.t1))
        B = len(runs)
        self.progress = _Progress(progress, self.n * B, "sample", r0.t0, r0.t1)
        self.wall = np.zeros(B)
        self.n_regular = np.full(B, self.n + 1)
        self.times = _sample_times(r0.t0, r0.t1, semantics.ts, self.n + 1)
        # samples integrated so far, and per run when it ended; with the
        # fixed-step plant every sample costs the same RHS evaluations
        self.steps = 0
        self.nstep = np.full(B, -1, dtype=np.int64)
        self.per_step = (int(system.has_control())
                         + (4 * semantics.substeps if semantics.plant_method == "rk4" else 0))
        self.start = _time.perf_counter()

    def run(self, X0):
        sys, sem, runs = self.sys, self.sem, self.runs
        B, n = len(runs), self.n
        # sample-major: each sample writes one contiguous block for the batch
        self.xs = np.empty((n + 1, B, X0.shape[1]))
        self.js = np.empty((n + 1, B), dtype=np.int64)
        self.ms = np.empty((n + 1, B, sys.n_agents), dtype=np.int64)
        self.active = np.arange(B)
        X = np.array(X0, dtype=float)
        M = np.array([r.modes for r in runs])
        J = np.zeros(B, dtype=np.int64)
        self.cb.start(runs, self.active)
        t0, t1 = runs[0].t0, runs[0].t1
        t = t0
        X, M, J = self._sample(0, t, X, M, J, "initial")
        has_control = sys.has_control()
        try:
            for kstep in range(n):
                if not self.active.size:
                    break
                t_next = min(t0 + (kstep + 1) * sem.ts, t1)
                S = self.cb.sigma(t, X, M, sem.surface_tol)
                U = self.cb.control(t, X, M, S) if has_control else None
                X, failed = self._step(t, t_next, X, M.copy(), U, S)
                self.steps += 1
                t = t_next
                finite = np.isfinite(X)
                bad = () if finite.all() else np.flatnonzero(~finite.all(axis=1))
                for row in bad:
                    if row not in failed:
                        failed[row] = ("non_finite", "the state became non-finite between "
                                       f"t={float(t - sem.ts)!r} and t={float(t)!r}")
                if failed:
                    X, M, J = self._drop(failed, kstep + 1, X, M, J)
                    if not self.active.size:
                        break
                X, M, J = self._sample(kstep + 1, t, X, M, J, "sample")
                if kstep % PROGRESS_EVERY == 0:
                    self.progress.update((kstep + 1) * B, t)
            for b in self.active:
                runs[b].end("finished", f"reached t={runs[b].t1!r}")
                self.wall[b] = _time.perf_counter() - self.start
        finally:
            self.progress.close()

    def _drop(self, ended, n_regular, X, M, J):
        """End the runs at rows ``ended`` ({row: (status, message)}) with
        ``n_regular`` regular samples stored, and compact them out."""
        keep = np.ones(self.active.size, dtype=bool)
        for row, (status, message) in ended.items():
            b = self.active[row]
            self.runs[b].end(status, message)
            self.wall[b] = _time.perf_counter() - self.start
            self.n_regular[b] = n_regular
            self.nstep[b] = self.steps
            keep[row] = False
        self.active, X, M, J = self.active[keep], X[keep], M[keep], J[keep]
        if self.active.size:
            self.cb.start([self.runs[b] for b in self.active], self.active)
        return X, M, J

    def _sample(self, k, t, X, M, J, predicate):
        """Store regular sample ``k`` of the active runs, then take their
        urgent edges; runs whose jumps end them are compacted out."""
        active = self.active
        if active.size == len(self.runs):
            # no run has ended yet: plain slices, cheaper than an index array
            self.xs[k], self.js[k], self.ms[k] = X, J, M
        else:
            self.xs[k, active], self.js[k, active], self.ms[k, active] = X, J, M
        if self.sys.batched:
            cache = {}
            rows = np.flatnonzero(self.cb.candidates(t, X, M, 0.0, cache))
            xrows = X
        else:
            cache, rows = None, range(active.size)
            xrows = self.cb.rows(X)
        ended, resets = {}, {}
        for row in rows:
            r = self.runs[active[row]]
            r.k = k
            ev = self.cb.row_eval(int(row), cache) if self.sys.batched else self.cb.evals[row]
            x = xrows[row]
            try:
                xn, changed = r.fire(t, x, 0.0, predicate, ev)
            except _Stop as stop:
                ended[row] = (stop.status, stop.message)
                continue
            if changed:
                if xn is not x:
                    resets[row] = xn
                M[row] = r.modes
                J[row] = r.j
        if resets:
            # a new array: callbacks may have remembered the old one by identity
            X = X.copy()
            for row, xn in resets.items():
                X[row] = xn
        if ended:
            X, M, J = self._drop(ended, k + 1, X, M, J)
        return X, M, J

    def _step(self, t, t_next, X, M, U, S):
        """One sampling interval of the plant with the held control.

        Returns the new states and ``{row: (status, message)}`` of runs whose
        adaptive plant integration failed.
        """
        sem, cb = self.sem, self.cb
        if sem.plant_method != "rk4":
            return self._step_adaptive(t, t_next, X, M, U, S, [self.runs[b] for b in self.active])

        step = cb.step_fn(X, M, U)
        if step is None:
            f = cb.plant_fn(X, M, U, S)

            def step(tt, h, x):
                return rk4_step(f, tt, h, x)
        h = (t_next - t) / sem.substeps
        x = X
        for s in range(sem.substeps):
            x = step(t + s * h, h, x)
            if x.shape != X.shape:
                raise ValueError(f"System plant_step: returned shape {x.shape}, the states have shape {X.shape}; "
                                 "a plant step returns the state at t + h")
        return x, {}

    def _step_adaptive(self, t, t_next, X, M, U, S, runs):
        """Adaptive plant integration, run by run (each run its own steps,
        as alone; single-run callbacks only)."""
        out = np.array(X)
        failed = {}
        for row, r in enumerate(runs):
            def f(tt, x, row=row, r=r):
                r.nfev += 1
                return self.cb.plant_row(row, tt, x, M, U, S)
            sol = solve_ivp(f, (t, t_next), X[row], method=self.sem.plant_method,
                            rtol=self.sem.rtol, atol=self.sem.atol)
            if sol.status == -1:
                failed[row] = ("solver_failed",
                               f"plant integration failed on [{float(t)!r}, {float(t_next)!r}]: {sol.message}")
            out[row] = sol.y[:, -1]
        return out, failed

    def traces(self, reduce=None):
        """Per run, its `Trace` (or ``reduce(trace)``), in batch order."""
        out = []
        for b, r in enumerate(self.runs):
            nk = int(self.n_regular[b])
            x, j, m = self.xs[:nk, b], self.js[:nk, b], self.ms[:nk, b]
            t = self.times[:nk]
            if r.rec_t:
                pos = np.asarray(r.after) + 1
                t = np.insert(t, pos, r.rec_t)
                j = np.insert(j, pos, r.rec_j)
                x = np.insert(x, pos, np.array(r.rec_x), axis=0)
                m = np.insert(m, pos, np.array(r.rec_m), axis=0)
            else:
                t, x, j, m = t.copy(), x.copy(), j.copy(), m.copy()
            steps = self.steps if self.nstep[b] < 0 else int(self.nstep[b])
            r.nstep += steps
            r.nfev += steps * self.per_step
            tr = r.trace(t, j, x, m, float(self.wall[b]))
            out.append(tr if reduce is None else reduce(tr))
        return out


def rk4_step(f, t, h, x):
    """One classical Runge-Kutta step of ``x' = f(t, x)`` over ``[t, t + h]``.

    The definition of the sampled plant step (``Sampled(plant_method='rk4')``):
    a system's ``plant_step`` must give these values bit for bit.

    Parameters
    ----------
    f : callable
        ``f(t, x) -> dx``, same shape as ``x``.
    t, h : float
        Start and length of the step [s].
    x : ndarray

    Returns
    -------
    ndarray
        The state at ``t + h``.
    """
    k1 = f(t, x)
    if k1.shape != x.shape:
        raise ValueError(f"plant/flow: returned shape {k1.shape}, the states have shape {x.shape}")
    k2 = f(t + h / 2, x + h / 2 * k1)
    k3 = f(t + h / 2, x + h / 2 * k2)
    k4 = f(t + h, x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _sample_times(t0, t1, ts, count):
    """The first ``count`` sample times ``min(t0 + k ts, t1)``, computed as
    the loop computes them (bit for bit)."""
    return np.array([t0] + [min(t0 + k * ts, t1) for k in range(1, count)], dtype=float)


def run_sampled(system, X0, modes0, t_span, params, semantics, progress, reduce=None):
    """Run a batch of sampled-data simulations; return one `Trace` per run
    (or ``reduce(trace)``), in batch order.

    Parameters
    ----------
    X0 : ndarray, shape (B, n_state)
    modes0 : list of B lists of location indices
    params : list of B dicts
    """
    runs = [_SampledRun(system, p, semantics, t_span, m) for p, m in zip(params, modes0)]
    batch = _SampledBatch(system, runs, semantics, progress)
    batch.run(X0)
    return batch.traces(reduce)
