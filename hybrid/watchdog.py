"""The no-progress rules of a continuous-time run, in one object.

A run can stop making progress in ways that no error reports: the root
finder returns the start of the segment (Stalls), the solver stops at roots
that change nothing (Idle stops), the side of a surface flips back and forth
(Side flips, of the Sides rule), the solver's step collapses (Crawl), the
work grows without bound (Work budget), sliding is left and re-entered at
one instant (Sliding exits). `Watchdog` owns the state of each of these
rules, those of the module docstring of ``hybrid/engine.py``, and ends the
run with a `_Stop` naming what is stuck; one method per rule, named as the
rule. The integration (``hybrid/continuous.py``) only reports what happened.
"""

from .engine import (CRAWL_RTOL, MAX_IDLE_STOPS, MAX_SIDE_FLIPS, MAX_STALLS, NFEV_GRACE_S, STALL_RTOL,
                     ZENO_DWELL_FRACTION, _Stop)

__all__ = ["Watchdog"]


class Watchdog:
    """The no-progress rules of one continuous-time run.

    Parameters
    ----------
    semantics : Continuous
        Reads ``zeno_dwell``, ``max_crawl_evals``, ``max_nfev_per_second``.
    t_span : (float, float)
        The run's time span [s]; the default Zeno dwell is
        ``ZENO_DWELL_FRACTION * (t1 - t0)``.
    names : callable
        ``names(hit) -> list of str``: the ``label:kind name`` of the watched
        functions of a stop, for the messages.
    label : callable
        ``label(agent, slot) -> str``: ``label:surface`` of one surface of
        an agent's current location, for the messages.

    Attributes
    ----------
    dwell : float
        Zeno dwell [s]: stops (idle stops, side flips) closer than this to
        the previous one count as in a row.
    """

    def __init__(self, semantics, t_span, names, label):
        self.t0 = float(t_span[0])
        self.dwell = semantics.zeno_dwell or ZENO_DWELL_FRACTION * (float(t_span[1]) - self.t0)
        self._names, self._label = names, label
        self._stalls = 0
        self._stalled = set()                 # stall keys of the functions that stopped without progress
        self._idle = 0
        self._kept = set()                    # (agent, slot) that kept their side at the previous idle stop
        self._flips = {}                      # (agent, slot) -> (time, count) of side corrections in a row
        self._exited = {}                     # (agent, slot) -> time of the last sliding exit
        budget = semantics.max_nfev_per_second
        self._budget = None if budget is None else float(budget)
        self._max_crawl = semantics.max_crawl_evals
        self._open_crawl(self.t0, 0)

    # -- Stalls ---------------------------------------------------------------------------

    def stall(self, t, t_new, hit):
        """Count a stop at ``t_new`` of the segment started at ``t``.

        A stop that advanced time by at most ``STALL_RTOL * max(1, |t|)``
        made no progress: its functions (``hit``, `_Watched` records) are
        remembered for `stalled`, and more than `MAX_STALLS` such stops in a
        row end the run as ``'stalled'``. A stop with progress forgets them.
        """
        if t_new - t > STALL_RTOL * max(1.0, abs(t)):
            self._stalls = 0
            self._stalled.clear()
            return
        self._stalled.update(w.stall_key for w in hit if w.stall_key is not None)
        self._stalls += 1
        if self._stalls > MAX_STALLS:
            raise _Stop("stalled", f"no time progress: {MAX_STALLS} events in a row at t={float(t_new)!r} "
                        f"(last: {', '.join(self._names(hit))})")

    def stalled(self, key):
        """Whether the function of stall key ``key`` stopped the integration
        without time progress in the stops since the last progress: it must
        then cross a band of ``event_tol`` to stop again (a tangency)."""
        return key in self._stalled

    # -- Idle stops -----------------------------------------------------------------------

    def idle_stop(self, changed, t_prev, t, hit, kept, last_step):
        """Count a stop at ``t`` (the previous one at ``t_prev``); return the
        first step of the next segment (None: the solver's own choice).

        Parameters
        ----------
        changed : bool
            Whether the stop changed the discrete state (an edge fired, a
            surface side or the sliding set changed).
        t_prev, t : float
            The previous stop and this one [s].
        hit : list of _Watched
            The functions of this stop, for the message.
        kept : set of (agent, slot)
            Surfaces of this stop that kept their side (a graze, or a root of
            the interpolant that did not resolve the surface).
        last_step : float
            The solver's last step before the stop [s] (0 if none).

        A stop that changes nothing within `dwell` of the previous one is
        idle; more than `MAX_IDLE_STOPS` in a row end the run as
        ``'stalled'``. When a surface keeps its side at two idle stops in a
        row, the restart goes on with the solver's step at the root instead
        of a fresh initial step over the stretch it did not resolve.
        """
        is_idle = not changed and t - t_prev < self.dwell
        self._idle = self._idle + 1 if is_idle else 0
        if self._idle > MAX_IDLE_STOPS:
            raise _Stop("stalled", f"no progress: {MAX_IDLE_STOPS} events in a row changed nothing (no edge, "
                        f"surface side or sliding set), each less than {self.dwell:.3g} s after the "
                        f"previous one, up to t={float(t)!r} (last: {', '.join(self._names(hit))}); the solver "
                        "cannot resolve these event functions here (a surface or guard far steeper than "
                        "the state's error control sees, or chattering)")
        first_step = last_step if is_idle and self._kept & kept and last_step > 0.0 else None
        self._kept = kept if is_idle else set()
        return first_step

    # -- Sides: side flips ----------------------------------------------------------------

    def side_flip(self, key, t):
        """Count a correction at ``t`` of the side of surface ``key``
        ``(agent, slot)``: more than `MAX_SIDE_FLIPS` in a row, each within
        `dwell` of the previous one, end the run as ``'stalled'`` (the side
        cannot be decided there)."""
        last = self._flips.get(key)
        count = last[1] + 1 if last is not None and t - last[0] < self.dwell else 1
        self._flips[key] = (t, count)
        if count > MAX_SIDE_FLIPS:
            raise _Stop("stalled", f"the side of surface {self._label(*key)} cannot be decided at "
                        f"t={float(t)!r}: {MAX_SIDE_FLIPS} times in a row the flow of each side carried "
                        "the state to the other side, and the equivalent value of sliding is not in "
                        "[-1, 1] (the flow inside the sliding region differs from its limits on the sides)")

    # -- Sliding exits --------------------------------------------------------------------

    def sliding_exit(self, key, t):
        """Record that the motion left sliding on surface ``key`` at ``t``."""
        self._exited[key] = t

    def just_exited(self, key, t):
        """Whether sliding on ``key`` was left at this very instant ``t``: the
        side it left on is tangent, and sliding does not resume before time
        passes (the motion continues on that side)."""
        return self._exited.get(key) == t

    # -- Crawl ------------------------------------------------------------------------------

    def _open_crawl(self, t, nfev):
        # the crawl window: its start, its span in simulated time, the nfev at its start
        self._crawl = (t, CRAWL_RTOL * max(1.0, abs(t)), nfev)

    def crawl(self, t, nfev, sliding):
        """Check the crawl rule at a right-hand-side evaluation at ``t``, the
        ``nfev``-th of the run: more than ``max_crawl_evals`` evaluations
        while simulated time advances by less than ``CRAWL_RTOL * max(1,
        |t|)`` end the run as ``'stalled'``, naming ``sliding`` (the sliding
        set, ``(agent, slot)`` pairs)."""
        t0, span, n0 = self._crawl
        if t - t0 > span:
            self._open_crawl(t, nfev)
        elif self._max_crawl is not None and nfev - n0 > self._max_crawl:
            on = ", ".join(self._label(a, j) for a, j in sliding)
            raise _Stop("stalled", f"the solver crawls: {nfev - n0} right-hand-side evaluations while "
                        f"simulated time advanced by less than {span:.3g} s, at "
                        f"t={float(t)!r} (sliding on: {on or 'nothing'}); the step size collapsed")

    # -- Work budget ------------------------------------------------------------------------

    def work_budget(self, t, nfev):
        """More than ``max_nfev_per_second`` evaluations per simulated second,
        after `NFEV_GRACE_S`, end the run as ``'solver_failed'``."""
        if self._budget is not None and nfev > self._budget * (t - self.t0 + NFEV_GRACE_S):
            raise _Stop("solver_failed",
                        f"work budget exceeded: {nfev} right-hand-side evaluations by t={float(t)!r} "
                        f"(max_nfev_per_second={self._budget:g}); the solver crawls (stiff or "
                        "exploding dynamics, or huge gains)")
