"""A crossing inside a step cut short by another event is located, not skipped.

``solve_ivp`` compares the signs of the event functions at its step nodes
only. When one event ends a step early (here a declared kink), the point
where it stops was never compared with the step's start by the solver: a
surface that changed sign between the two crossed there unseen. Before the
fix the engine restarted at the kink with the old side of that surface (the
side invariant broken: ``sign(s) != sigma``) and the flow used the wrong side
until the surface came back.

Closed form: a clock ``x0' = 1`` and ``x1' = sigma`` with the surface ``s =
(x0 - c)^2 - delta^2``, negative on ``(c - delta, c + delta)`` only, and a kink
at ``x0 = c``, inside that dip. The surface is transversal at both roots
(``ds/dt = 2 (x0 - c)`` does not depend on ``sigma``), so the Filippov
solution crosses twice and ``x1(T) = T - 4 delta``.
"""

import numpy as np

import hybrid

C, DELTA, T = 0.5, 1e-3, 1.0


def _surface(t, x, p):
    return (x[0] - C) ** 2 - DELTA ** 2


def _kinks(t, x, p):
    # a kink the flow does not really have: it only makes the solver stop
    # inside the dip, where no step node falls
    return np.array([x[0] - C])


def _automaton():
    return hybrid.Automaton("a", [hybrid.Location(
        "on", flow=lambda t, x, p, s: [1.0, s[0]], surfaces=[_surface], surface_names=["dip"], kinks=_kinks)])


def test_a_crossing_before_a_kink_stop_in_the_same_step_is_located():
    a = _automaton()
    sem = hybrid.Continuous(rtol=1e-9, atol=1e-12)
    tr = hybrid.simulate(a, [0.0, 0.0], "on", (0.0, T), semantics=sem)
    assert tr.status == "finished", tr.message
    assert tr.stats["kink_stops"] == 1
    # the stop at the kink is inside the dip, where the side is -1
    assert np.min(np.abs(tr.t - C)) <= 1e-9
    # both roots of the dip are stops (stored samples)
    for root in (C - DELTA, C + DELTA):
        assert np.min(np.abs(tr.t - root)) <= 1e-9, root
    # closed form: x1 = T - 4 delta (-1 on the dip of length 2 delta)
    assert abs(tr.x[-1, 1] - (T - 4 * DELTA)) <= 1e-9
    # and the independent check finds no side or residual violation
    check = hybrid.check_solution(hybrid.System(a), tr)
    assert check.ok, check.message
