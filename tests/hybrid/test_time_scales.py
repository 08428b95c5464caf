"""Declared time scales of a flow: continuous time bounds its steps by them (contract rule 8).

The closed form: a clock ``x0`` and ``x1' = cos(phi)``, with ``phi`` the
bearing of a point that passes at distance ``d0`` at time ``t0``, so that
``cos(phi) = (x0 - t0) / hypot(x0 - t0, d0)`` turns from -1 to +1 within a
few ``d0`` and ``x1(T) = hypot(T - t0, d0) - hypot(t0, d0)``. The bearing
turns at the rate ``d0 / ((x0 - t0)^2 + d0^2)``, at most the inverse of the
distance ``hypot(x0 - t0, d0)`` over the speed 1: that is the time scale the
location declares (a distance to the singularity over a speed, which falls
no faster than time passes; the inverse of the rate itself, quadratic in
``x0 - t0``, would let one step reach the turn from far away). scipy's RK45
alone, at ``rtol = atol = 1e-6``,
steps across the turn and ends thousands of tolerances away from the closed
form for some ``t0``: its embedded error estimate samples too few stages of
the turn to see it.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hybrid
from hybrid.engine import SCALE_FLOOR, SCALE_RATIO, STEP_FRACTION

T, TOL = 1.0, 1e-6
#: Passage times spread over the run, as a sweep would place them.
T0 = np.linspace(0.3, 0.7, 21)


def _flow(t0, d0):
    def flow(t, x, p):
        return np.array([1.0, (x[0] - t0) / np.hypot(x[0] - t0, d0)])
    return flow


def _scale(t0, d0):
    def time_scale(t, x, p):
        return np.array([np.hypot(x[0] - t0, d0)])
    return time_scale


def _units(x1, t0, d0):
    exact = np.hypot(T - t0, d0) - np.hypot(t0, d0)
    return abs(x1 - exact) / (TOL + TOL * abs(exact))


def _run(t0, d0, declared=True):
    loc = hybrid.Location("on", flow=_flow(t0, d0), time_scale=_scale(t0, d0) if declared else None)
    a = hybrid.Automaton("a", [loc])
    return hybrid.simulate(a, [0.0, 0.0], "on", (0.0, T), semantics=hybrid.Continuous(rtol=TOL, atol=TOL))


def test_rk45_alone_misses_the_turn():
    # the defect the declaration answers, in scipy's solver itself
    worst = max(_units(solve_ivp(lambda t, x, t0=t0: _flow(t0, 1e-4)(t, x, None), (0.0, T), [0.0, 0.0],
                                 rtol=TOL, atol=TOL).y[1, -1], t0, 1e-4)
                for t0 in T0)
    assert worst > 1e3


@pytest.mark.parametrize("d0", [1e-3, 1e-4])
def test_a_declared_time_scale_keeps_the_closed_form(d0):
    worst = 0.0
    for t0 in T0:
        tr = _run(t0, d0)
        assert tr.status == "finished", tr.message
        assert tr.stats["scale_stops"] > 0 and not tr.events
        worst = max(worst, _units(tr.x[-1, 1], t0, d0))
        # every step within the bound of its segment: the declared scale at
        # the step's start is at least half the scale the bound was set from
        tau = _scale(t0, d0)(None, tr.x.T, None)[0]
        assert np.all(np.diff(tr.t) <= SCALE_RATIO * STEP_FRACTION * tau[:-1] * (1 + 1e-9))
    assert worst <= 20


def test_a_scale_below_the_floor_is_stepped_over_within_the_floor():
    # |f| <= 1 and |x| <= 1: the floor is SCALE_FLOOR tolerances over a rate of 2 / TOL
    d0 = 1e-6
    assert d0 < SCALE_FLOOR * TOL / 2
    worst = max(_units(_run(t0, d0).x[-1, 1], t0, d0) for t0 in T0)
    assert worst <= SCALE_FLOOR


def test_without_the_declaration_the_engine_keeps_rk45s_error():
    worst = max(_units(_run(t0, 1e-4, declared=False).x[-1, 1], t0, 1e-4) for t0 in T0)
    assert worst > 1e3


def test_time_scale_must_be_callable():
    with pytest.raises(hybrid.DeclarationError, match="time_scale"):
        hybrid.Location("on", flow=_flow(0.5, 1e-3), time_scale=1.0)
