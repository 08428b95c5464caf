"""Declared kinks of a flow: continuous time stops on them (contract rule 7).

An explicit Runge-Kutta step assumes a smooth flow; across a point where the
flow is continuous but its derivative jumps (a ``min``, a clipped weight) the
step keeps an error its embedded estimate does not see. A location declares
such sets with ``kinks``; the engine restarts the integration at each
crossing without any discrete change, as at a break in time.
"""

import numpy as np
import pytest

import hybrid

C, K, T = 5.0, 1.0, 6.0


def _flow(t, x, p):
    # x0 is a clock; x1' = K max(x0 - C, 0): continuous, kinked at x0 = C
    return np.array([1.0, K * max(x[0] - C, 0.0)])


def _kinks(t, x, p):
    return np.array([x[0] - C])


def test_the_engine_stops_at_a_declared_kink_and_matches_the_closed_form():
    a = hybrid.Automaton("a", [hybrid.Location("on", flow=_flow, kinks=_kinks)])
    sem = hybrid.Continuous(rtol=1e-6, atol=1e-6)
    tr = hybrid.simulate(a, [0.0, 0.0], "on", (0.0, T), semantics=sem)
    assert tr.status == "finished", tr.message
    assert tr.stats["kink_stops"] == 1 and tr.j[-1] == 0 and not tr.events
    # a stop, hence a stored sample, at the kink t = C (x0 is the clock)
    assert np.min(np.abs(tr.t - C)) <= 1e-9
    # closed form x1(T) = K (T - C)^2 / 2, to a few tolerances
    exact = K * (T - C) ** 2 / 2
    assert abs(tr.x[-1, 1] - exact) <= 20 * (1e-6 + 1e-6 * exact)
    assert hybrid.check_solution(hybrid.System(a), tr).ok


def test_kinks_must_be_callable():
    with pytest.raises(hybrid.DeclarationError, match="kinks"):
        hybrid.Location("on", flow=_flow, kinks=[_kinks])
