"""Execution of a `System` under `Continuous` or `Sampled` semantics.

The driver `simulate` (in ``simulate.py``) validates the input and calls
`run`. Discrete semantics shared by both:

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
  tangency) must next cross a band of ``event_tol``; 100 stops in a row
  without progress end the run as ``'zeno'``.
- **Sliding** (``sliding='filippov'``). At a surface crossing both sides'
  ``ds/dt`` decide: crossing, or sliding with the equivalent ``sigma`` until
  it leaves ``[-1, 1]`` (itself an event); after such an exit the motion
  continues on the side it left on and does not re-enter sliding at the same
  instant. A surface function that jumps across zero is crossed.
"""

import time as _time

import numpy as np
from scipy.integrate import solve_ivp

from .automaton import pick
from .filippov import equivalent_sigma, side_rates
from .trace import Event, SlidingInterval, Trace, jsonable
from .zeno import tail_estimate

__all__ = ["run"]


class _NonFinite(Exception):
    pass


class _Stop(Exception):
    def __init__(self, status, message):
        super().__init__(message)
        self.status, self.message = status, message


class _Run:
    """Mutable state of one simulation run."""

    def __init__(self, system, params, semantics, t_span, modes, progress):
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
        self.rec_t, self.rec_j, self.rec_x, self.rec_m = [], [], [], []
        self.events = []
        self.sliding = []
        self.slide_start = {}                 # (agent, slot) -> start time
        self.sigma = np.zeros((system.n_agents, max(1, system.n_slots)))
        self.agent_times = [[] for _ in range(system.n_agents)]
        self.agent_edges = [[] for _ in range(system.n_agents)]
        self.zeno = None
        self.bar = None
        if progress:
            from tqdm.auto import tqdm
            self.bar = tqdm(total=self.t1 - self.t0, unit="s", desc="simulate", leave=False)
            self._bar_t = self.t0

    # -- bookkeeping ------------------------------------------------------------

    def record(self, t, x):
        if (self.rec_t and self.rec_t[-1] == t and self.rec_j[-1] == self.j
                and np.array_equal(self.rec_x[-1], x)):
            return
        self.rec_t.append(t)
        self.rec_j.append(self.j)
        self.rec_x.append(np.array(x, dtype=float))
        self.rec_m.append(self.modes.copy())

    def tick(self, t):
        if self.bar is not None:
            self.bar.update(t - self._bar_t)
            self._bar_t = t

    def rhs_raw(self, t, x, modes, sigma):
        self.nfev += 1
        dx = self.sys.rhs(t, x, self.p, modes, sigma)
        if dx.shape != x.shape:
            raise ValueError(f"flow: returned shape {dx.shape}, the state has shape {x.shape}")
        if not np.all(np.isfinite(dx)):
            raise _NonFinite(f"non-finite derivative at t={t!r}")
        return dx

    # -- discrete transitions ---------------------------------------------------

    def _enabled(self, i, t, x, tol, cache):
        _, a, k = self.sys.agents[i]
        for e in a.outgoing[self.modes[i]]:
            h = e.guard.holds(t, x, self.p, tol, cache)
            if (np.ravel(h)[k] if np.ndim(h) else h):
                return e
        return None

    def _candidates(self, t, x, tol, cache):
        """Agents that may have an enabled edge, found with one vectorized
        guard evaluation per (automaton, location, edge)."""
        mask = np.zeros(self.sys.n_agents, dtype=bool)
        for a, base, li, _, here in self.sys.occupancy(self.modes):
            for e in a.outgoing[li]:
                h = e.guard.holds(t, x, self.p, tol, cache)
                mask[base:base + a.copies] |= here & h
        return np.flatnonzero(mask).tolist()

    def fire(self, t, x, tol, predicate):
        """Apply urgent edges at instant ``t``; return the new state and the
        agents whose mode changed."""
        cap = self.sem.max_jumps_per_instant
        fired = []
        changed = set()
        label = predicate
        cache = {}
        candidates = self._candidates(t, x, tol, cache)
        while candidates:
            any_fired = False
            for i in candidates:
                e = self._enabled(i, t, x, tol, cache)
                if e is None:
                    continue
                lab, a, k = self.sys.agents[i]
                if not fired:
                    self.record(t, x)
                if e.reset is not None:
                    xn = e.reset(t, x, self.p, k) if a.copies > 1 else e.reset(t, x, self.p)
                    x = np.array(xn, dtype=float)
                    if x.shape != self.rec_x[-1].shape:
                        raise ValueError(f"reset of edge {e.name!r}: returned shape {x.shape}, "
                                         f"the state has shape {self.rec_x[-1].shape}")
                    if not np.all(np.isfinite(x)):
                        raise _Stop("non_finite", f"reset of edge {e.name!r} of agent {lab!r} at "
                                    f"t={t!r} produced a non-finite state")
                    cache = {}
                self.modes[i] = a.index(e.target)
                self.j += 1
                self.events.append(Event(float(t), self.j, lab, e.name, e.source, e.target, label))
                self.agent_times[i].append(float(t))
                self.agent_edges[i].append(e.name)
                self.record(t, x)
                fired.append(f"{lab}:{e.name}")
                changed.add(i)
                any_fired = True
                label = "cascade"
                if len(fired) > cap:
                    names = sorted(set(fired))
                    raise _Stop("instantaneous_loop",
                                f"more than {cap} jumps at t={t!r} without time passing; "
                                f"edges in the loop: {', '.join(names)}")
            if not any_fired:
                break
            candidates = range(self.sys.n_agents)
        return x, changed

    # -- result -------------------------------------------------------------------

    def trace(self, status, message, wall):
        if self.bar is not None:
            self.bar.close()
        t_last = self.rec_t[-1] if self.rec_t else self.t0
        for key in sorted(self.slide_start):
            self.close_slide(key, t_last)
        sys = self.sys
        names = [a.location_names for _, a, _ in sys.agents]
        x = np.array(self.rec_x) if self.rec_x else np.zeros((0, 0))
        return Trace(self.rec_t, self.rec_j, x, np.array(self.rec_m).reshape(-1, sys.n_agents),
                     sys.labels, names, self.events, self.sliding,
                     {"nfev": self.nfev, "nstep": self.nstep, "nevents": self.nevents,
                      "njumps": self.j, "wall_time_s": wall},
                     jsonable(self.p), self.sem.to_dict(), status, message, self.zeno)

    def open_slide(self, key, t):
        a, j = key
        name = self.sys.location(a, self.modes[a]).surface_names[j]
        self.slide_start[key] = (float(t), name)

    def close_slide(self, key, t_end):
        start, name = self.slide_start.pop(key)
        self.sliding.append(SlidingInterval(self.sys.agents[key[0]][0], name, start, float(t_end)))

    # -- Zeno -------------------------------------------------------------------------

    def check_zeno(self, agents, t_end):
        """Stop when an agent's event times shrink geometrically below the dwell."""
        tail = self.sem.zeno_tail
        dwell = self.sem.zeno_dwell or 1e-4 * (self.t1 - self.t0)
        for i in agents:
            if np.unique(self.agent_times[i]).size < tail + 2:
                continue
            fit = tail_estimate(self.agent_times[i], tail)
            if fit is None or fit[2] >= dwell:
                continue
            t_z, r, last = fit
            edges = sorted(set(self.agent_edges[i][-tail:]))
            lab = self.sys.agents[i][0]
            self.zeno = {"agent": lab, "edges": edges, "accumulation_time": t_z, "ratio": r}
            raise _Stop("zeno", f"agent {lab!r}: event times accumulate (edges {', '.join(edges)}; "
                        f"last interval {last:.3g} s, ratio {r:.4g}); estimated accumulation "
                        f"time {t_z:.10g} s; stopped at t={t_end!r}")


# ============================================================================ continuous


class _Continuous:
    def __init__(self, run):
        self.r = run
        self.sys = run.sys
        self.sem = run.sem
        self.sliding = []                     # list of (agent, slot)
        self._exited = {}                     # (agent, slot) -> time of the last sliding exit
        self._stalled = set()                 # event keys that stopped again without progress
        self._memo = None

    # sigma for the RHS under the chosen sliding treatment
    def rhs(self, t, x):
        r = self.r
        if self.sem.sliding in ("none", "boundary_layer") and self.sys.n_slots:
            sigma = self._smooth_sigma(t, x)
            return r.rhs_raw(t, x, r.modes, sigma)
        if self.sliding:
            return self._slide(t, x)[1]
        return r.rhs_raw(t, x, r.modes, r.sigma)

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
        seq, f, _ = equivalent_sigma(self.sys, r.p, r.rhs_raw, t, x, r.modes, r.sigma, self.sliding)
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
        up, down = side_rates(self.sys, r.p, r.rhs_raw, t, x, r.modes, r.sigma, i, jj)
        if self._exited.get((i, jj)) == t:
            # the motion has just left the sliding region here (sigma_eq reached
            # +-1): the side it left on is tangent, so sliding does not resume
            # at the same instant; it continues on that side
            return
        if up < 0 < down:
            self.sliding.append((i, jj))
            self._memo = None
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
        h = 1e-7 * max(1.0, abs(t0))
        ahead = g(t0 + h, x0 + h * f0)
        if abs(g0) > self.sem.event_tol and np.sign(g0) == np.sign(ahead):
            return g
        sentinel = ahead if ahead != 0 else 1.0
        if key in self._stalled:
            band = self.sem.event_tol if sentinel > 0 else -self.sem.event_tol
            return lambda t, y: g(t, y) + band

        def wrapped(t, y):
            return sentinel if t == t0 else g(t, y)
        return wrapped

    def events(self, t0, x0):
        r, sys = self.r, self.sys
        f0 = self.rhs(t0, x0)
        fns, kinds = [], []
        memos = {}
        for i, (_, a, k) in enumerate(sys.agents):
            seen = set()
            for e in a.outgoing[r.modes[i]]:
                for atom in e.guard.atoms():
                    if id(atom) in seen:
                        continue
                    seen.add(id(atom))
                    g = _member(atom.violation, r.p, k, memos, id(atom))
                    fns.append(self._disarmed(g, t0, x0, f0, (i, id(atom))))
                    kinds.append(("atom", i, str(atom), (i, id(atom))))
            if self.sem.sliding == "filippov":
                loc = a.locations[r.modes[i]]
                for jj, s in enumerate(loc.surfaces):
                    if (i, jj) in self.sliding:
                        continue
                    g = _member(s, r.p, k, memos, id(s))
                    fns.append(self._disarmed(g, t0, x0, f0, (i, jj)))
                    kinds.append(("surface", i, jj, (i, jj)))
        for n, key in enumerate(self.sliding):
            def exit_fn(t, y, n=n):
                return 1.0 - abs(self._slide(t, y)[0][n])
            fns.append(exit_fn)
            kinds.append(("exit", key[0], key[1], None))
        for fn in fns:
            fn.terminal = True
            fn.direction = 0
        return fns, kinds

    # -- main loop ----------------------------------------------------------------------

    def run(self, x0, t_eval):
        r, sem = self.r, self.sem
        t, x = r.t0, np.array(x0, dtype=float)
        x, changed = r.fire(t, x, sem.event_tol, "initial")
        self.init_surfaces(t, x, range(self.sys.n_agents))
        r.record(t, x)
        stalls = 0
        while t < r.t1:
            fns, kinds = self.events(t, x)
            kw = dict(sem.solve_ivp_kwargs)
            sol = solve_ivp(lambda tt, yy: self.rhs(tt, yy), (t, r.t1), x, method=sem.method,
                            rtol=sem.rtol, atol=sem.atol, max_step=sem.max_step, events=fns or None,
                            dense_output=t_eval is not None, **kw)
            r.nstep += max(0, sol.t.size - 1)
            if sol.status == -1:
                raise _Stop("solver_failed", f"solve_ivp failed at t={sol.t[-1]!r}: {sol.message}")
            self._store(sol, t, t_eval)
            t_new, x_new = float(sol.t[-1]), sol.y[:, -1].copy()
            r.tick(t_new)
            if sol.status == 0:
                return
            r.nevents += 1
            stalled = t_new - t <= 1e-14 * max(1.0, abs(t))
            stalls = stalls + 1 if stalled else 0
            fired = [n for n, te in enumerate(sol.t_events) if te.size]
            if stalled:
                self._stalled.update(kinds[n][3] for n in fired if kinds[n][3] is not None)
            else:
                self._stalled.clear()
            if stalls > 100:
                kinds_here = sorted({f"{self.sys.agents[kinds[n][1]][0]}:{kinds[n][0]}"
                                     for n, te in enumerate(sol.t_events) if te.size})
                raise _Stop("zeno", f"no time progress: 100 events in a row at t={t_new!r} "
                            f"(last: {', '.join(kinds_here)})")
            t, x = t_new, x_new
            atoms = [kinds[n] for n in fired if kinds[n][0] == "atom"]
            for n in fired:
                kind, i, jj, _ = kinds[n]
                if kind == "surface":
                    v = self.sys.surface_values(t, x, r.p, i, r.modes[i])[jj]
                    if abs(v) > self.sem.event_tol * 1e3:
                        # the surface function jumped across zero: no sliding
                        # decision, take the side it jumped to
                        h = 1e-7 * max(1.0, abs(t))
                        ahead = self.sys.surface_values(t + h, x + h * self.rhs(t, x), r.p, i,
                                                        r.modes[i])[jj]
                        r.sigma[i, jj] = 1.0 if ahead >= 0 else -1.0
                    else:
                        self.decide(t, x, i, jj)
                elif kind == "exit":
                    seq = self._slide(t, x)[0][self.sliding.index((i, jj))]
                    self._leave((i, jj), t)
                    r.sigma[i, jj] = float(np.sign(seq)) or 1.0
                    self._exited[(i, jj)] = t
            x_before = x
            x, changed = r.fire(t, x, sem.event_tol, atoms[0][2] if atoms else "surface")
            if changed:
                reset = not np.array_equal(x_before, x)
                self.init_surfaces(t, x, range(self.sys.n_agents) if reset else sorted(changed))
                r.check_zeno(changed, t)

    def _store(self, sol, t_start, t_eval):
        r = self.r
        if t_eval is None:
            for tt, yy in zip(sol.t[1:], sol.y.T[1:]):
                r.record(float(tt), yy)
            return
        t_end = float(sol.t[-1])
        inside = t_eval[(t_eval > t_start) & (t_eval < t_end)]
        for tt in inside:
            r.record(float(tt), sol.sol(tt))
        r.record(t_end, sol.y[:, -1])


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


# ============================================================================ sampled


class _Sampled:
    def __init__(self, run):
        self.r = run
        self.sys = run.sys
        self.sem = run.sem

    def sigma(self, t, x):
        values, used = self.sys.surface_matrix(t, x, self.r.p, self.r.modes)
        on = np.abs(values) <= self.sem.surface_tol
        return np.where(used & ~on, np.sign(values), 0.0)

    def run(self, x0, t_eval):
        r, sem, sys = self.r, self.sem, self.sys
        ts = sem.ts
        n = int(np.ceil((r.t1 - r.t0) / ts - 1e-9))
        x = np.array(x0, dtype=float)
        t = r.t0
        x, _ = r.fire(t, x, 0.0, "initial")
        r.record(t, x)
        has_control = sys.has_control()
        for kstep in range(n):
            t_next = min(r.t0 + (kstep + 1) * ts, r.t1)
            sigma = self.sigma(t, x) if sys.n_slots else r.sigma
            if has_control:
                u = sys.compute_control(t, x, r.p, r.modes, sigma)
                r.nfev += 1
            else:
                u = None
            plant = self._plant(u, sigma)
            x = self._step(plant, t, t_next, x)
            r.nstep += 1
            t = t_next
            if not np.all(np.isfinite(x)):
                raise _Stop("non_finite", f"the state became non-finite between t={t - ts!r} and t={t!r}")
            r.record(t, x)
            x, _ = r.fire(t, x, 0.0, "sample")
            if kstep % 50 == 0:
                r.tick(t)
        r.tick(r.t1)

    def _plant(self, u, sigma):
        r, sys = self.r, self.sys
        modes = r.modes.copy()

        def f(t, x):
            r.nfev += 1
            dx = sys.compute_plant(t, x, r.p, modes, u, sigma)
            return dx
        return f

    def _step(self, f, t, t_next, x):
        sem = self.sem
        if sem.plant_method == "rk4":
            h = (t_next - t) / sem.substeps
            for s in range(sem.substeps):
                tt = t + s * h
                k1 = f(tt, x)
                k2 = f(tt + h / 2, x + h / 2 * k1)
                k3 = f(tt + h / 2, x + h / 2 * k2)
                k4 = f(tt + h, x + h * k3)
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            return x
        sol = solve_ivp(f, (t, t_next), x, method=sem.plant_method, rtol=sem.rtol, atol=sem.atol)
        if sol.status == -1:
            raise _Stop("solver_failed", f"plant integration failed on [{t!r}, {t_next!r}]: {sol.message}")
        return sol.y[:, -1]


def run(system, x0, modes0, t_span, params, semantics, t_eval, progress):
    """Run one simulation and return its `Trace` (never raises on a failed run)."""
    r = _Run(system, params, semantics, t_span, modes0, progress)
    engine = _Continuous(r) if semantics.name == "continuous" else _Sampled(r)
    start = _time.perf_counter()
    status, message = "finished", f"reached t={r.t1!r}"
    try:
        engine.run(x0, t_eval)
    except _Stop as stop:
        status, message = stop.status, stop.message
    except _NonFinite as exc:
        status, message = "non_finite", str(exc)
    wall = _time.perf_counter() - start
    return r.trace(status, message, wall)
