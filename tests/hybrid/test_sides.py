"""The side invariant of continuous time: a side is the sign of its surface.

Where a surface ``s_j`` is farther than ``event_tol`` from zero, the flow must
use ``sigma_j = sign(s_j)`` (hybrid/engine.py, Sides). The stored samples of
a trace do not carry ``sigma``, so these tests read the side off the motion:
for the relays below ``x' = -sigma + b(t)`` with ``b`` in closed form, so the
increment between two samples tells which side the flow used.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings, HealthCheck
from hypothesis import strategies as st

import hybrid

EVENT_TOL = hybrid.Continuous().event_tol


def _s(t, x, p):
    return x[0]


def _inside_term_flow(t, x, p, sigma):
    # x' = -sign(x) on both sides (attractive at x = 0), but a term switched
    # on strictly inside the sliding region (as the paper's "v_i if eps_f = 0")
    # puts the equivalent value at 3, outside [-1, 1]: no sliding motion
    sg = sigma[0]
    return np.array([-sg + (3.0 if abs(sg) < 1 else 0.0)])


def test_failed_sliding_attempt_does_not_leave_a_wrong_side():
    # Before the side invariant, the failed attempt took side -1 and the state
    # ran off to x = 2.5 at t = 3 with the flow of the negative side (x' = +1)
    # on the positive side, where the declaration says x' = -1.
    a = hybrid.Automaton("a", [hybrid.Location("on", flow=_inside_term_flow, surfaces=[_s],
                                               surface_names=["x"])])
    tr = hybrid.simulate(a, [0.5], "on", (0.0, 3.0), semantics=hybrid.Continuous(rtol=1e-9, atol=1e-12))
    # x' = -1 until x = 0 at t = 0.5 (closed form); never beyond the side band after
    reached = tr.t >= 0.5 + 1e-9
    assert np.max(np.abs(tr.x[reached, 0])) <= 2 * hybrid.engine.SIDE_BAND * EVENT_TOL
    # the side cannot be decided there: the run says so and names the surface
    assert tr.status == "stalled"
    assert "a:x" in tr.message and "cannot be decided" in tr.message
    assert tr.t[-1] < 0.6


def _relay_family(amps, freqs, phases):
    n = len(amps)

    def flow(t, x, p, modes, sigma):
        return -sigma[:, 0] + np.asarray(amps) * np.sin(np.asarray(freqs) * t + np.asarray(phases))

    fam = hybrid.Automaton("relay", [hybrid.Location("on", surfaces=[lambda t, x, p: x],
                                                     surface_names=["x"])], copies=n)
    return hybrid.System(fam, flow=flow)


def _b_integral(a, w, ph, t0, t1):
    """Closed form of the integral of ``a sin(w t + ph)`` over ``[t0, t1]``."""
    return a / w * (math.cos(w * t0 + ph) - math.cos(w * t1 + ph))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.floats(0.3, 2.5), st.floats(0.5, 3.0), st.floats(0.0, 6.28),
                          st.floats(-1.0, 1.0)), min_size=1, max_size=3))
def test_relay_family_every_stored_step_uses_the_side_of_its_surface(agents):
    amps, freqs, phases, x0 = (list(v) for v in zip(*agents))
    sem = hybrid.Continuous(rtol=1e-10, atol=1e-12)
    tr = hybrid.simulate(_relay_family(amps, freqs, phases), np.array(x0), "on", (0.0, 6.0), semantics=sem)
    assert tr.status == "finished", tr.message
    band = hybrid.engine.SIDE_BAND * sem.event_tol
    for i, (a, w, ph) in enumerate(zip(amps, freqs, phases)):
        x = tr.x[:, i]
        for k in range(len(tr.t) - 1):
            t0, t1 = tr.t[k], tr.t[k + 1]
            if t1 <= t0:
                continue
            # both ends clearly on one side: the whole step is (no event between
            # stored samples), and the increment is the flow of that side
            if min(abs(x[k]), abs(x[k + 1])) > 2 * band and np.sign(x[k]) == np.sign(x[k + 1]):
                want = -np.sign(x[k]) * (t1 - t0) + _b_integral(a, w, ph, t0, t1)
                assert abs((x[k + 1] - x[k]) - want) < 1e-7 + 1e-6 * (t1 - t0), (i, t0, t1)


def _held_input_system(breaks):
    # x' = u(t), u = 1 on [0, 1), 3 on [1, 2): x(2) = 4 from x(0) = 0
    def flow(t, x, p):
        return np.array([1.0 if t < 1.0 else 3.0])
    a = hybrid.Automaton("h", [hybrid.Location("on", flow=flow)])
    return hybrid.System([a], breaks=breaks)


def test_continuous_time_stops_at_the_breaks_of_a_held_input():
    sem = hybrid.Continuous(rtol=1e-6, atol=1e-6)
    tr = hybrid.simulate(_held_input_system(lambda p: [1.0, 5.0]), [0.0], "on", (0.0, 2.0), semantics=sem)
    assert tr.status == "finished"
    assert 1.0 in tr.t.tolist()                      # a stop at the break, not a step over it
    k = tr.t.tolist().index(1.0)
    assert abs(tr.x[k, 0] - 1.0) < 1e-12             # the piece [0, 1) integrates u = 1 only
    assert abs(tr.x[-1, 0] - 4.0) < 10 * (sem.atol + sem.rtol * 4.0)
    assert hybrid.check_solution(_held_input_system(lambda p: [1.0]), tr).ok


def test_breaks_must_be_finite():
    with pytest.raises(ValueError, match="breaks"):
        hybrid.simulate(_held_input_system(lambda p: [float("nan")]), [0.0], "on", (0.0, 2.0))
