"""Continuous-time semantics: event-locating integration of one run.

`run_continuous` integrates a run with ``solve_ivp`` between events, under
the rules of the module docstring of ``hybrid/engine.py`` (Crossings only,
Sliding, Sides, Probes, Breaks); the no-progress rules (Stalls, Idle stops,
Side flips, Crawl, Work budget) are the run's `Watchdog`
(``hybrid/watchdog.py``). The discrete transitions are the shared ones of
`_Run` (``hybrid/engine.py``).
"""

import time as _time
from dataclasses import dataclass

import numpy as np

from .automaton import pick
from .engine import (BREAK_LEFT, KINK_REPEATS, LOOKAHEAD, SCALE_FLOOR, SCALE_RATIO, SIDE_BAND, STEP_FRACTION,
                     SURFACE_JUMP, _DictEval, _NonFinite, _Progress, _Run, _Stop, integrate)
from .filippov import equivalent_sigma, probe_plan, side_rates
from .watchdog import Watchdog

__all__ = ["run_continuous"]


@dataclass(frozen=True)
class _Watched:
    """One event function of a continuous-time segment.

    Attributes
    ----------
    kind : {'atom', 'surface', 'side', 'exit', 'off', 'kink', 'scale'}
        Guard atom crossing, discontinuity surface crossing, the side
        invariant, the sliding weight leaving ``[-1, 1]``, the state leaving
        the band of a surface slid on, a kink of the
        flow (``Location(kinks=...)``), or a declared time scale leaving the
        octave the step bound was set for (``Location(time_scale=...)``);
        at the last two the integration restarts, nothing discrete changes.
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


class _Continuous:
    """Event-detecting integration of one run (``solve_ivp`` between events)."""

    def __init__(self, run, progress):
        self.r = run
        self.sys = run.sys
        self.sem = run.sem
        self.ev = _DictEval(run.sys, run.p)
        self.sliding = []                     # list of (agent, slot)
        self.watch = Watchdog(self.sem, (run.t0, run.t1), self._names, self._surface_label)
        self._break = None                    # the break that ends the current piece, if any
        self._break_left = None               # the instant the flow is evaluated at for it
        self._memo = None
        self._plan = (None, None)             # (modes bytes, sliding set) -> probe plan
        self._kink_stops = {}                 # kink stall key -> (time of its last stop, stops in a row)
        self.max_step = np.inf                # the segment's step bound from the time scales
        self.scale_note = None                # (scale, agent, below the floor) of the segment's shortest scale
        self.progress = _Progress(progress, run.t1 - run.t0, "s", run.t0, run.t1)

    def rhs_raw(self, t, x, modes, sigma):
        r = self.r
        r.nfev += 1
        self.watch.crawl(t, r.nfev, self.sliding)
        self.watch.work_budget(t, r.nfev)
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
        x_bytes = x.tobytes()
        if m is not None and m[0] == t and m[1] == x_bytes:
            return m[2], m[3]
        r = self.r
        # the probe plan depends on the modes and the sliding set only: kept
        # while both stay, which is most solver steps
        key = (r.modes.tobytes(), tuple(self.sliding))
        if self._plan[0] != key:
            self._plan = (key, probe_plan(self.sys, r.modes, self.sliding))
        seq, f, _ = equivalent_sigma(self.sys, r.p, self.rhs_raw, t, x, r.modes, r.sigma, self.sliding,
                                     plan=self._plan[1], bound=True)
        self._memo = (t, x_bytes, seq, f)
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
        if self.watch.just_exited((i, jj), t):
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
                        self._exit(key, t, v)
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
        if abs(g0) > self.sem.event_tol and not self.watch.stalled(key):
            # off the surface, and the look-ahead lands beyond it: a crossing
            # nearer than the look-ahead (a side just corrected, say) keeps
            # its sign at half the interpolated distance and is watched as it
            # is; a function that jumps at t0 has changed sign already there
            h_near = h * abs(g0) / (abs(g0) + abs(ahead)) / 2.0
            if np.sign(g(t0 + h_near, x0 + h_near * f0)) == np.sign(g0):
                return g
        sentinel = ahead if ahead != 0 else 1.0
        if self.watch.stalled(key):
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
        widths = {}
        self._scale_watch(t0, x0, f0, memos, fns, watched)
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
                    # the side invariant (hybrid/engine.py, Sides): positive
                    # while the state is on side sigma or within the band of
                    # the surface, so it is armed at every segment start
                    side = float(r.sigma[i, jj])
                    fns.append(_side_function(g, side, band))
                    watched.append(_Watched("side", i, slot=jj, stall_key=("side", i, jj)))
            loc = ag.automaton.locations[r.modes[i]]
            if loc.kinks is not None:
                # one event function per kink of this agent's location; the
                # number of kinks from one evaluation per family and segment
                width = widths.get(id(loc.kinks))
                if width is None:
                    width = widths[id(loc.kinks)] = np.atleast_2d(
                        np.asarray(loc.kinks(t0, x0, r.p), dtype=float)).shape[-1]
                for c in range(width):
                    last, row = self._kink_stops.get(("kink", i, c), (-np.inf, 0))
                    if row >= KINK_REPEATS and t0 - last < self.watch.dwell:
                        # a motion that stays on the kink (sliding along it,
                        # chattering): not watched until the dwell has passed
                        continue
                    g = _member(loc.kinks, r.p, ag.copy, memos, id(loc.kinks), c)
                    fns.append(self._disarmed(g, t0, x0, f0, ("kink", i, c)))
                    watched.append(_Watched("kink", i, slot=None, stall_key=("kink", i, c)))
        for n, key in enumerate(self.sliding):
            def exit_fn(t, y, n=n):
                return 1.0 - abs(self._slide(t, y)[0][n])
            fns.append(exit_fn)
            watched.append(_Watched("exit", key[0], slot=key[1]))
            # the surface slid on itself: the state leaving its band (a function
            # that jumps off zero inside a step, an equivalent flow that drifts)
            # ends the sliding there (hybrid/engine.py, Sliding)
            i, jj = key
            s = self.sys.agents[i].automaton.locations[r.modes[i]].surfaces[jj]
            g = _member(s, r.p, self.sys.agents[i].copy, memos, id(s))
            limit = SURFACE_JUMP * self.sem.event_tol
            fns.append(lambda t, y, g=g: limit - abs(g(t, y)))
            watched.append(_Watched("off", i, slot=jj))
        for fn, w in zip(fns, watched):
            fn.terminal = True
            # a side or off-surface function fires only when the state leaves its band
            fn.direction = -1 if w.kind in ("side", "off") else 0
        return fns, watched

    def _scale_watch(self, t0, x0, f0, memos, fns, watched):
        """The step bound of the segment from the declared time scales, and
        their event functions (``hybrid/engine.py``, Time scales).

        Sets ``self.max_step`` to `STEP_FRACTION` of the smallest scale at
        the start that is longer than the segment's floor (``inf`` without
        one). A scale is read just after ``t0``, at the first-order
        look-ahead, and its event functions take that value up to the
        look-ahead: a scale that jumps where a stop located it (a participant
        entering or leaving a band, say) counts with its value after the
        jump, as the side of a surface does. Each agent with a scale above
        the floor is watched for falling below the smallest over
        `SCALE_RATIO` (or the floor), and the agent holding it for growing
        past `SCALE_RATIO` times it; an agent below the floor, for growing
        past `SCALE_RATIO` times the floor.
        """
        r = self.r
        h = LOOKAHEAD * max(1.0, abs(t0))
        # the time in which the flow, changing by twice its size at the
        # start, moves the state by SCALE_FLOOR units of the tolerance
        speed = np.max(2.0 * np.abs(f0) / (self.sem.atol + self.sem.rtol * np.abs(x0)), initial=0.0)
        floor = SCALE_FLOOR / speed if speed > 0 else np.inf
        scales = []
        for i, ag in enumerate(self.sys.agents):
            loc = ag.automaton.locations[r.modes[i]]
            if loc.time_scale is not None:
                g = _member(loc.time_scale, r.p, ag.copy, memos, id(loc.time_scale))
                tau = float(g(t0 + h, x0 + h * f0))
                if tau < np.inf:
                    scales.append((tau, i, g))
        above = [s for s in scales if s[0] > floor]
        tau0 = min(s[0] for s in above) if above else np.inf
        self.max_step = STEP_FRACTION * tau0
        shortest = min(scales, key=lambda s: s[0]) if scales else None
        self.scale_note = (shortest[0], shortest[1], shortest[0] <= floor) if shortest else None
        for tau, i, g in scales:
            if tau <= floor:
                # the octave above the floor: no restarts while a scale hovers at it
                watches = [(-1.0, SCALE_RATIO * floor)]
            elif tau == tau0:
                watches = [(1.0, -max(tau0 / SCALE_RATIO, floor)), (-1.0, SCALE_RATIO * tau0)]
            else:
                watches = [(1.0, -max(tau0 / SCALE_RATIO, floor))]
            for sign, offset in watches:
                fns.append(_scale_function(g, t0, h, tau, sign, offset))
                watched.append(_Watched("scale", i, stall_key=("scale", i)))

    def scale_remark(self):
        """For a run that ends early: the shortest declared time scale of its
        last segment (how near a singularity of the flow it ended), or ``''``."""
        if self.scale_note is None:
            return ""
        tau, i, below = self.scale_note
        loc = self.sys.agents[i].automaton.location_names[self.r.modes[i]]
        where = ", below the step floor: a singularity of the flow" if below else ""
        return (f"; the shortest time scale of the flow there: {self.sys.labels[i]} ({loc}) {tau:.3g} s{where} "
                f"(hybrid/engine.py, Time scales)")

    # -- main loop ----------------------------------------------------------------------

    def run(self, x0, t_eval):
        r, sem = self.r, self.sem
        t, x = r.t0, np.array(x0, dtype=float)
        x, changed = r.fire(t, x, sem.event_tol, "initial", self.ev)
        self.init_surfaces(t, x, range(self.sys.n_agents))
        r.record(t, x)
        first_step = None
        breaks = self._breaks()
        try:
            while t < r.t1:
                # the next instant where the flow jumps in time: the solver stops there
                nb = np.searchsorted(breaks, t, side="right")
                t_bound = min(r.t1, float(breaks[nb])) if nb < breaks.size else r.t1
                self._break = t_bound if t_bound < r.t1 else None
                self._break_left = t_bound - BREAK_LEFT * max(1.0, abs(t_bound))
                self.leave_outside(t, x)
                fns, watched = self.events(t, x)
                kwargs = dict(sem.solve_ivp_kwargs)
                if first_step is not None:
                    kwargs["first_step"] = min(first_step, kwargs.get("first_step", np.inf), t_bound - t)
                # the solver clips every step, its first included, to max_step
                sol = integrate(self.rhs, (t, t_bound), x, method=sem.method, rtol=sem.rtol, atol=sem.atol,
                                max_step=min(sem.max_step, self.max_step), events=fns or None,
                                dense_output=True, **kwargs)
                r.nstep += max(0, sol.t.size - 1)
                if sol.status == -1:
                    raise _Stop("solver_failed", f"solve_ivp failed at t={float(sol.t[-1])!r}: {sol.message}")
                missed = _probe(sol, t, fns, t_eval, [w.kind != "exit" for w in watched])
                if missed is None:
                    t_new, x_new = float(sol.t[-1]), sol.y[:, -1].copy()
                    fired = [n for n, te in enumerate(sol.t_events) if te.size] if sol.status == 1 else []
                else:
                    t_new, fired = missed
                    x_new = sol.sol(t_new)
                    r.nprobed += 1
                self._store(sol, t, t_eval, t_new, x_new)
                self.progress.update(t_new - r.t0, t_new, f", nfev={r.nfev}")
                if not fired and t_bound >= r.t1:
                    return
                hit = [watched[n] for n in fired]
                # a stop for a break, kink or scale changes nothing discrete unless a
                # guard holds there: one of its atoms crossed at the same root, a few
                # ulps later, and restarting would disarm it (hybrid/engine.py, Kinks)
                quiet = all(w.kind in ("kink", "scale") for w in hit)
                urgent = quiet and self._edge_enabled(t_new, x_new)
                if not fired and not urgent:
                    # a break of the flow in time: restart there, nothing discrete changes
                    t, x, first_step = t_new, x_new, None
                    continue
                self.watch.stall(t, t_new, hit)
                if quiet and not urgent:
                    # nothing discrete changes: restart there, as at a break,
                    # past a kink or under the bound of a time scale's new octave
                    if all(w.kind == "scale" for w in hit):
                        r.nscales += 1
                    else:
                        r.nkinks += 1
                    for w in hit:
                        if w.kind == "kink":
                            last, row = self._kink_stops.get(w.stall_key, (-np.inf, 0))
                            self._kink_stops[w.stall_key] = (t_new, row + 1 if t_new - last < self.watch.dwell else 1)
                    t, x, first_step = t_new, x_new, None
                    continue
                r.nevents += 1
                before = self._discrete_state()
                t_prev, t, x = t, t_new, x_new
                kept = self._on_events(t, x, hit, watched)
                x = self._fire_edges(t, x, hit, (hit[0].kind if hit else "break") if urgent else None)
                self.assert_sides(t, x)
                # the solver's step at the root (from its last node): the
                # first step of the restart after a second idle stop of a
                # surface that kept its side (hybrid/engine.py, Idle stops)
                last = float(sol.t[-1] - sol.t[-2]) if sol.t.size > 1 else 0.0
                first_step = self.watch.idle_stop(self._discrete_state() != before, t_prev, t, hit, kept, last)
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

    def _on_events(self, t, x, hit, watched):
        """Surface crossings and sliding exits found at ``(t, x)``; return the
        surfaces ``(agent, slot)`` of ``hit`` that kept their side.

        ``solve_ivp`` reports only the first terminal event of a step, so
        other watched surfaces that cross at the same instant (up to
        ``event_tol``, the rule of `init_surfaces`) are decided here too;
        otherwise they would be left behind on the side they came from.
        """
        kept = set()
        for w in hit:
            if w.kind == "surface":
                if self._on_surface(t, x, w.agent, w.slot):
                    kept.add((w.agent, w.slot))
            elif w.kind == "exit":
                self._on_exit(t, x, w.agent, w.slot)
            elif w.kind == "side":
                self._on_side(t, x, w.agent, w.slot)
            elif w.kind == "off":
                self._on_off(t, x, w.agent, w.slot)
        if not any(w.kind == "surface" for w in hit):
            return kept
        r = self.r
        done = {(w.agent, w.slot) for w in hit if w.kind == "surface"}
        others = [w for w in watched if w.kind == "surface" and (w.agent, w.slot) not in done]
        if not others:
            return kept
        values, _ = self.sys.surface_matrix(t, x, r.p, r.modes)
        for w in others:
            if (w.agent, w.slot) not in self.sliding and abs(values[w.agent, w.slot]) <= self.sem.event_tol:
                self.decide(t, x, w.agent, w.slot)
        return kept

    def _ahead(self, t, x, i, jj):
        """Surface ``jj`` of agent ``i`` just after ``t``: at the first-order
        look-ahead ``LOOKAHEAD * max(1, |t|)`` along the current flow (its
        sign beyond a function that jumps at ``t``)."""
        r = self.r
        h = LOOKAHEAD * max(1.0, abs(t))
        return self.sys.surface_values(t + h, x + h * self.rhs(t, x), r.p, i, r.modes[i])[jj]

    def _on_surface(self, t, x, i, jj):
        """Decide surface ``jj`` of agent ``i`` at its event; return whether
        it kept its side (no crossing where a root was located: a graze, or
        the solver's interpolant did not resolve the surface:
        ``hybrid/engine.py``, Idle stops)."""
        r = self.r
        side = r.sigma[i, jj]
        v = self.sys.surface_values(t, x, r.p, i, r.modes[i])[jj]
        if abs(v) > self.sem.event_tol * SURFACE_JUMP:
            # the surface function jumped across zero: no sliding decision,
            # take the side it jumped to
            r.sigma[i, jj] = 1.0 if self._ahead(t, x, i, jj) >= 0 else -1.0
        else:
            self.decide(t, x, i, jj)
        return (i, jj) not in self.sliding and r.sigma[i, jj] == side

    def _on_side(self, t, x, i, jj):
        """The state left the band of a surface on the side opposite to the
        one its flow uses (a side decided at the surface was not where the
        motion went): the side becomes the sign of the surface, a fact."""
        r = self.r
        # the sign just after t: where the state leaves the band, and beyond
        # a surface function that jumps there
        r.sigma[i, jj] = 1.0 if self._ahead(t, x, i, jj) > 0 else -1.0
        r.side_corrections += 1
        self.watch.side_flip((i, jj), t)

    def _on_off(self, t, x, i, jj):
        """The state left the band ``SURFACE_JUMP * event_tol`` of a surface
        slid on: the sliding ends there, on the side of the surface's sign
        just after ``t`` (as a surface found off zero at a segment start,
        `leave_outside`)."""
        r = self.r
        if (i, jj) not in self.sliding:
            return
        ahead = self._ahead(t, x, i, jj)
        self._leave((i, jj), t)
        r.sigma[i, jj] = 1.0 if ahead > 0 else -1.0
        r.off_surface_exits += 1
        self.watch.sliding_exit((i, jj), t)

    def assert_sides(self, t, x):
        """Set the side of every surface away from zero (``|s| > event_tol``)
        that is not slid on to the sign of the surface (the side invariant,
        ``hybrid/engine.py``, Sides): after exits, failed sliding attempts,
        resets and every other stop, a side is a fact, not an assumption."""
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

    def leave_outside(self, t, x):
        """Sliding exits found at a segment start (``hybrid/engine.py``,
        Sliding): every surface slid on whose equivalent value is outside
        ``[-1, 1]`` there is left on the side that value points to.

        The exit event ``1 - |sigma_eq|`` fires only where it changes sign
        inside a segment; a value that jumps out where the integration
        stopped for something else (another agent's crossing or jump, a
        kink, a time scale, a break) starts the next segment negative and
        would never fire, and the motion would slide on with the clipped
        field, which is no Filippov solution. So is every surface slid on
        whose function is farther than ``SURFACE_JUMP * event_tol`` from
        zero there (it jumped off zero at that stop, as a surface at its own
        event, `_on_surface`: gate_ca where gamma changes sign): the state
        is off the surface, on the side of its sign (a side is a fact). The
        surfaces left can change the others' joint values, so this repeats
        until every value left is inside; a surface left at zero takes the
        side its equivalent value points to, as at an exit event."""
        if not self.sliding:
            return
        r = self.r
        values, _ = self.sys.surface_matrix(t, x, r.p, r.modes)
        off = [key for key in self.sliding if abs(values[key]) > SURFACE_JUMP * self.sem.event_tol]
        for key in off:
            self._leave(key, t)
            r.sigma[key] = float(np.sign(values[key]))
            r.restart_exits += 1
        while self.sliding:
            seq, _ = self._slide(t, x)
            out = [(key, v) for key, v in zip(self.sliding, seq) if abs(v) > 1.0]
            if not out:
                break
            for key, v in out:
                self._exit(key, t, v)
                r.restart_exits += 1

    def _on_exit(self, t, x, i, jj):
        self._exit((i, jj), t, self._slide(t, x)[0][self.sliding.index((i, jj))])

    def _exit(self, key, t, seq):
        """Leave sliding on ``key`` at ``t`` on the side its equivalent value
        ``seq`` points to (``+1`` at zero), not to re-enter at that instant."""
        self._leave(key, t)
        self.r.sigma[key] = float(np.sign(seq)) or 1.0
        self.watch.sliding_exit(key, t)

    def _edge_enabled(self, t, x):
        """Whether some agent has an enabled edge at ``(t, x)`` (guards with
        the tolerance ``event_tol`` of `_fire_edges`)."""
        return bool(self.ev.candidates(self.r.modes, t, x, self.sem.event_tol, self.ev.first_cache()))

    def _fire_edges(self, t, x, hit, stop=None):
        """Guard atoms: urgent edges, then the surfaces of changed locations.
        ``stop`` names a stop of no event of its own (``'kink'``, ``'scale'``,
        ``'break'``) where a guard holds: the predicate of its events."""
        r = self.r
        atoms = [w for w in hit if w.kind == "atom"]
        x_before = x
        label = stop or (atoms[0].atom_name if atoms else "surface")
        x, changed = r.fire(t, x, self.sem.event_tol, label, self.ev)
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
            # the solver's nodes before t_end (an event located before the
            # last node ends the segment there)
            for tt, yy in zip(sol.t[1:], sol.y.T[1:]):
                if tt >= t_end:
                    break
                r.record(float(tt), yy)
            r.record(t_end, x_end)
            return
        inside = t_eval[(t_eval > t_start) & (t_eval < t_end)]
        for tt in inside:
            r.record(float(tt), sol.sol(tt))
        r.record(t_end, x_end)


def _probe(sol, t_start, fns, t_eval, probed):
    """The first event of ``fns`` that the solver's nodes did not see
    (``hybrid/engine.py``, Probes).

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
    probed : list of bool
        Which functions to probe: surfaces, side functions and guard atoms
        (steep functions of a smooth state). A sliding exit ``1 - |sigma_eq|``
        is left to the solver's nodes: each evaluation solves for the
        equivalent value, and it is as smooth as the state.

    Returns
    -------
    (t, [n]) or None
        The located instant and the index of the function that fires there,
        or None when every sign change is at a node (then ``sol``'s own
        event, if any, stands).
    """
    if not fns or sol.t.size < 2:
        return None
    nodes = sol.t
    t_end = float(nodes[-1])
    probes = np.zeros(0) if t_eval is None else t_eval[(t_eval > t_start) & (t_eval < t_end)]
    probes = probes[~np.isin(probes, nodes)]
    if probes.size == 0:
        return _cut_step(sol, fns, probed)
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
    which = [n for n in range(len(fns)) if probed[n]]
    # point by point, so that the functions of one family share one
    # evaluation of their surfaces at each (t, y) (the memo of `_member`)
    G = np.empty((len(which), ts.size))
    for k, tt in enumerate(ts):
        y = np.ascontiguousarray(ys[:, k])
        for row, n in enumerate(which):
            G[row, k] = fns[n](float(tt), y)
    best = None
    for row, n in enumerate(which):
        fn, g = fns[n], G[row]
        cand = np.flatnonzero(_sign_changes(g, fn.direction) & unseen)
        if cand.size == 0:
            continue
        k = int(cand[0])
        a, b = float(ts[k]), float(ts[k + 1])
        if best is not None and a >= best[0]:
            continue
        root = _brent(fn, sol.sol, a, b)
        if root is not None and root < t_end and (best is None or root < best[0]):
            best = (root, [n])
    if best is None and not np.any((probes > nodes[-2]) & (probes < t_end)):
        return _cut_step(sol, fns, probed)
    return best


def _cut_step(sol, fns, probed):
    """The first sign change the solver did not compare in a step that a
    terminal event cut short (``hybrid/engine.py``, Probes).

    ``solve_ivp`` compares each function's signs at the two ends of the
    steps it takes; when an event ends the integration inside a step, the
    last point ``sol.t[-1]`` is the event, not that step's end, so the pair
    (last node, event) was never compared: a function that changed sign
    between them crossed unseen before the event. Only the functions that
    did not fire in that step are read (a fired one's root is the event).

    Returns
    -------
    (t, [n]) or None
        As `_probe`.
    """
    if sol.status != 1 or sol.t.size < 2:
        return None
    a, b = float(sol.t[-2]), float(sol.t[-1])
    ya, yb = np.ascontiguousarray(sol.y[:, -2]), np.ascontiguousarray(sol.y[:, -1])
    best = None
    for n, fn in enumerate(fns):
        if not probed[n] or (sol.t_events[n].size and sol.t_events[n][-1] > a):
            continue
        if not _sign_changes(np.array([fn(a, ya), fn(b, yb)]), fn.direction)[0]:
            continue
        root = _brent(fn, sol.sol, a, b)
        if root is not None and root < b and (best is None or root < best[0]):
            best = (root, [n])
    return best


def _sign_changes(g, direction):
    """Which consecutive pairs of values ``g`` of an event function change
    sign in its ``direction`` (``solve_ivp``'s: 1 up, -1 down, 0 both), the
    earlier value not at zero (a function at zero there stopped already)."""
    up = (g[:-1] <= 0) & (g[1:] >= 0)
    down = (g[:-1] >= 0) & (g[1:] <= 0)
    return {1: up, -1: down}.get(direction, up | down) & (g[:-1] != 0)


def _brent(fn, interp, a, b):
    """Root of ``fn(t, interp(t))`` in ``[a, b]``, to the precision
    ``solve_ivp`` locates its own events with; None when the two ends,
    interpolated one by one, no longer bracket a sign change (a value at
    round-off from zero, interpolated with the other points, had the
    other sign)."""
    fa, fb = fn(a, interp(a)), fn(b, interp(b))
    if fb == 0.0:
        return b
    if fa == 0.0 or np.sign(fa) == np.sign(fb):
        return None
    from scipy.optimize import brentq   # loaded on first use (start-up time)

    return brentq(lambda tt: fn(tt, interp(tt)), a, b, xtol=4 * np.finfo(float).eps)


def _side_function(g, side, band):
    """``side * s(t, y) + band``: negative once surface ``s`` is farther than
    ``band`` from zero on the side opposite to ``side`` (the side invariant)."""
    def fn(t, y):
        return side * g(t, y) + band
    return fn


def _scale_function(g, t0, h, start, sign, offset):
    """``sign * tau(t, y) + offset`` for a time scale ``tau = g(t, y)``, with
    ``tau`` taken as ``start``, its value at the look-ahead ``t0 + h``, up to
    there: a scale that jumps at ``t0`` (where a stop was located, which is
    where a participant's weight reaches 0 or 1, say) does not stop the
    integration again on the side of the jump it left."""
    def fn(t, y):
        return sign * (start if t - t0 <= h else g(t, y)) + offset
    return fn


def _member(fn, p, k, memos, key, column=None):
    """Scalar event function ``(t, y) -> fn(t, y, p)[k]`` (``[..., column]``
    of that copy's row for functions of several values, the kinks) with a
    one-entry memo shared (through ``memos[key]``) by the copies of a
    family, so that they share one vectorized evaluation per (t, y)."""
    memo = memos.setdefault(key, [None, None, None])

    def g(t, y):
        # the state's bytes (docs/design.md §4, rule 3), not np.array_equal:
        # a tenth of the cost, and 0.0 and -0.0 are not taken for each other
        y_bytes = y.tobytes()
        if memo[0] != t or memo[1] != y_bytes:
            v = fn(t, y, p)
            # a function of several values per copy is remembered as rows
            memo[0], memo[1], memo[2] = t, y_bytes, v if column is None else np.atleast_2d(v)
        v = memo[2]
        if column is None:
            return pick(v, k)
        return float(v[k if v.shape[0] > 1 else 0, column])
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
        r.end(stop.status, stop.message + engine.scale_remark())
    except _NonFinite as exc:
        r.end("non_finite", str(exc))
    return r.own_trace(_time.perf_counter() - start)
