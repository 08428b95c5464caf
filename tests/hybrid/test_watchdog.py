"""The watchdog's no-progress rules (hybrid/engine.py: Stalls, Idle stops,
Side flips, Crawl, Work budget, Sliding), each rule on its own.

The runs that end by these rules are in test_reliability.py (stall, idle
stops, crawl, work budget, through injected solvers and stiff flows) and
test_sides.py (side flips); here each method of `Watchdog` is driven
directly, at the boundaries its docstring states, and the two rules whose
counts no run test reads (side flips in a row, no sliding re-entry at an
exit instant) are checked on their smallest automata.
"""

import math

import numpy as np
import pytest

import hybrid
from hybrid.continuous import _Continuous, _Watched
from hybrid.engine import (CRAWL_RTOL, MAX_IDLE_STOPS, MAX_SIDE_FLIPS, MAX_STALLS, NFEV_GRACE_S, STALL_RTOL,
                           _Run, _Stop)
from hybrid.watchdog import Watchdog
from hybrid_systems import relay

HIT = [_Watched("atom", 0, atom_name="x <= 0", stall_key=(0, 1))]


def watchdog(t_span=(0.0, 10.0), **semantics):
    names = lambda hit: sorted(f"a:{w.kind} {w.atom_name}" for w in hit)  # noqa: E731
    label = lambda agent, slot: f"a:s{slot}"  # noqa: E731
    return Watchdog(hybrid.Continuous(**semantics), t_span, names, label)


def test_stalls_count_stops_without_time_progress_and_progress_forgets_them():
    wd = watchdog()
    t = 1e3
    # an advance of half STALL_RTOL * |t| is no progress; twice it is
    for _ in range(MAX_STALLS):
        wd.stall(t, t + 0.5 * STALL_RTOL * t, HIT)
    assert wd.stalled((0, 1)) and not wd.stalled((0, 2))
    wd.stall(t, t + 2 * STALL_RTOL * t, HIT)
    assert not wd.stalled((0, 1))
    for _ in range(MAX_STALLS):
        wd.stall(t, t, HIT)
    with pytest.raises(_Stop) as stop:
        wd.stall(t, t, HIT)
    assert stop.value.status == "stalled"
    assert stop.value.message == f"no time progress: {MAX_STALLS} events in a row at t=1000.0 (last: a:atom x <= 0)"


def test_idle_stops_count_stops_that_change_nothing_within_the_dwell():
    wd = watchdog(t_span=(0.0, 10.0))           # default dwell: 1e-4 of the span
    assert wd.dwell == pytest.approx(1e-3, rel=1e-15)
    surface = {(0, 0)}
    # the first idle stop of a surface that kept its side: the solver chooses
    assert wd.idle_stop(False, 0.0, 1e-6, HIT, surface, 5e-7) is None
    # the second in a row: the restart takes the solver's step at the root
    assert wd.idle_stop(False, 1e-6, 2e-6, HIT, surface, 5e-7) == 5e-7
    # another surface, a zero step, a change, a stop two dwells later: none of these
    assert wd.idle_stop(False, 2e-6, 3e-6, HIT, {(0, 1)}, 5e-7) is None
    assert wd.idle_stop(False, 3e-6, 4e-6, HIT, {(0, 1)}, 0.0) is None
    assert wd.idle_stop(True, 4e-6, 5e-6, HIT, {(0, 1)}, 5e-7) is None
    assert wd.idle_stop(False, 5e-6, 6e-6, HIT, {(0, 1)}, 5e-7) is None
    assert wd.idle_stop(False, 6e-6, 6e-6 + 2e-3, HIT, {(0, 1)}, 5e-7) is None
    # a stop later than a dwell after the previous one is not idle: the count restarts
    t = 1.0
    for _ in range(MAX_IDLE_STOPS):
        wd.idle_stop(False, t, t + 1e-6, HIT, set(), 0.0)
        t += 1e-6
    wd.idle_stop(False, t, t + 2e-3, HIT, set(), 0.0)
    t += 2e-3
    for _ in range(MAX_IDLE_STOPS):
        wd.idle_stop(False, t, t + 1e-6, HIT, set(), 0.0)
        t += 1e-6
    with pytest.raises(_Stop, match=rf"no progress: {MAX_IDLE_STOPS} events in a row changed nothing.*"
                       r"each less than 0.001 s after.*\(last: a:atom x <= 0\)"):
        wd.idle_stop(False, t, t + 1e-6, HIT, set(), 0.0)


def test_side_flips_in_a_row_per_surface():
    wd = watchdog(zeno_dwell=0.1)
    for k in range(MAX_SIDE_FLIPS):
        wd.side_flip((0, 0), 0.05 * k)
        wd.side_flip((0, 1), 0.05 * k)          # another surface counts apart
    # a correction a dwell after the previous one starts a new row
    wd.side_flip((0, 1), 0.05 * (MAX_SIDE_FLIPS - 1) + 0.1)
    with pytest.raises(_Stop, match=r"the side of surface a:s0 cannot be decided at t=2\.5:"):
        wd.side_flip((0, 0), 0.05 * MAX_SIDE_FLIPS)
    wd.side_flip((0, 1), 0.05 * (MAX_SIDE_FLIPS - 1) + 0.15)


def test_crawl_counts_evaluations_within_a_window_of_simulated_time():
    wd = watchdog(max_crawl_evals=10)
    t = 4.0
    span = CRAWL_RTOL * t
    wd.crawl(t, 1, [])                          # opens a window at t = 4 (the first was at t0)
    for n in range(2, 12):
        wd.crawl(t + 0.5 * span, n, [])
    with pytest.raises(_Stop, match=r"the solver crawls: 11 right-hand-side evaluations.*sliding on: a:s3"):
        wd.crawl(t + 0.9 * span, 12, [(0, 3)])
    # past the window's span a new window opens: the count restarts
    wd = watchdog(max_crawl_evals=10)
    wd.crawl(t, 1, [])
    for n in range(2, 12):
        wd.crawl(t + 0.5 * span, n, [])
    wd.crawl(t + 1.5 * span, 12, [])
    for n in range(13, 23):
        wd.crawl(t + 1.6 * span, n, [])
    # max_crawl_evals=None leaves it to the work budget
    wd = watchdog(max_crawl_evals=None)
    for n in range(1, 1000):
        wd.crawl(0.0, n, [])


def test_work_budget_is_evaluations_per_simulated_second_after_the_grace():
    wd = watchdog(t_span=(2.0, 10.0), max_nfev_per_second=100.0)
    allowed = 100.0 * (0.5 + NFEV_GRACE_S)       # at t = t0 + 0.5 s
    wd.work_budget(2.5, int(allowed))
    with pytest.raises(_Stop) as stop:
        wd.work_budget(2.5, int(allowed) + 1)
    assert stop.value.status == "solver_failed"
    assert "work budget exceeded: 151 right-hand-side evaluations by t=2.5 (max_nfev_per_second=100)" \
        in stop.value.message
    watchdog(max_nfev_per_second=None).work_budget(0.0, 10 ** 9)


def test_no_sliding_reentry_at_the_exit_instant():
    """x' = -sigma + 0.5 sin t at x = 0: both sides point to the surface
    (-1 and +1 at t = 0), so a decision there slides with sigma_eq = 0.5 sin t;
    right after an exit at that instant it keeps the side it left on."""
    sem = hybrid.Continuous()
    system = hybrid.System([relay(0.5)])
    for t, exited, sliding, sigma in [(0.0, False, [(0, 0)], 0.0), (0.0, True, [], 1.0),
                                      (1e-3, True, [(0, 0)], 0.5 * math.sin(1e-3))]:
        run = _Run(system, {}, sem, (0.0, 1.0), [0])
        engine = _Continuous(run, False)
        run.sigma[0, 0] = 1.0
        if exited:
            engine.watch.sliding_exit((0, 0), 0.0)
        engine.decide(t, np.zeros(1), 0, 0)
        assert engine.sliding == sliding
        assert run.sigma[0, 0] == pytest.approx(sigma, rel=1e-12, abs=0.0)


def _inside_term_flow(t, x, p, sigma):
    # x' = -sign(x) on both sides, but +3 strictly inside the sliding region:
    # the equivalent value is 3, no sliding motion (tests/hybrid/test_sides.py)
    sg = sigma[0]
    return np.array([-sg + (3.0 if abs(sg) < 1 else 0.0)])


def test_a_surface_whose_side_cannot_be_decided_ends_after_max_side_flips():
    """x' = -1 from x = 0.5 reaches the surface at t = 0.5 with no correction
    before; from there every side flips to the other: the run ends at the
    correction after MAX_SIDE_FLIPS in a row, all within one Zeno dwell."""
    a = hybrid.Automaton("a", [hybrid.Location("on", flow=_inside_term_flow, surfaces=[lambda t, x, p: x[0]],
                                               surface_names=["x"])])
    sem = hybrid.Continuous(rtol=1e-9, atol=1e-12)
    tr = hybrid.simulate(a, [0.5], "on", (0.0, 3.0), semantics=sem)
    assert tr.status == "stalled"
    assert "a:x cannot be decided at t=" in tr.message and f"{MAX_SIDE_FLIPS} times in a row" in tr.message
    assert tr.stats["side_corrections"] == MAX_SIDE_FLIPS + 1
    dwell = 1e-4 * 3.0
    assert 0.5 <= tr.t[-1] < 0.5 + dwell
