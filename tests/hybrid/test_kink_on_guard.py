"""A guard that crosses where a kink stops the integration (``hybrid/engine.py``, Kinks).

The formation model's exit guard ``clearance >= r_exit`` and its kink
``r_exit - d_ij`` (the nearest participant's weight reaching 0) are one
function of the state written twice: the solver locates the kink's root a
few ulps before the guard's, stops there for the kink alone, and the guard,
at zero where the integration restarts, is disarmed until it crosses again.
It never does: the edge stayed enabled and did not fire. In run 40 of the
continuous evidence follower 0 stayed in ``avoidance`` 0.67 ms beyond its
exit radius, and the trace was 1.1e4 tolerances off the solution there.

Smallest system: a clock ``x' = 1`` in ``a`` with a kink at ``x = 1 - eps``
(``eps`` far below ``event_tol``) and the edge ``a -> b`` on ``x >= 1``: the
edge is taken at ``t = 1`` (the closed form), as an urgent edge whose guard
holds at a stop.
"""

import numpy as np
import pytest

import hybrid

EPS = 1e-12


def _system(kink_offset):
    flow = lambda t, x, p: np.array([1.0])                      # noqa: E731
    kinks = lambda t, x, p: np.array([x[0] - (1.0 - kink_offset)])  # noqa: E731
    a = hybrid.Location("a", flow=flow, kinks=kinks)
    b = hybrid.Location("b", flow=flow)
    edge = hybrid.Edge("a", "b", hybrid.above(lambda t, x, p: x[0], 1.0, name="x"))
    return hybrid.Automaton("clock", [a, b], [edge])


@pytest.mark.parametrize("kink_offset", [EPS, 0.0, -EPS])
def test_the_edge_is_taken_where_its_guard_meets_a_kink(kink_offset):
    aut = _system(kink_offset)
    tr = hybrid.simulate(aut, [0.0], "a", (0.0, 2.0), semantics=hybrid.Continuous(rtol=1e-9, atol=1e-9))
    assert tr.status == "finished", tr.message
    assert [(e.source, e.target) for e in tr.events] == [("a", "b")]
    assert tr.events[0].t == pytest.approx(1.0, abs=1e-9)
    assert hybrid.check_solution(hybrid.System(aut), tr).ok


def test_a_trace_that_flows_on_with_the_guard_held_is_not_a_solution():
    # the trace the engine made before: the clock in `a` up to t = 2, no event
    # (simulated without the edge), checked against the declaration with it
    aut = _system(EPS)
    alone = hybrid.Automaton("clock", [hybrid.Location("a", flow=aut.locations[0].flow), aut.locations[1]])
    tr = hybrid.simulate(alone, [0.0], "a", (0.0, 2.0), semantics=hybrid.Continuous(rtol=1e-9, atol=1e-9))
    assert tr.status == "finished" and not tr.events and tr.x[-1, 0] == pytest.approx(2.0)
    chk = hybrid.check_solution(hybrid.System(aut), tr)
    assert not chk.ok and chk.counts["guard"] >= 1
    first = next(v for v in chk.violations if v.kind == "guard")
    assert first.t > 1.0 and "not taken" in first.detail
    # the honest trace of the same run passes (rule 7 asks nothing of it)
    assert hybrid.check_solution(hybrid.System(aut), hybrid.simulate(
        aut, [0.0], "a", (0.0, 2.0), semantics=hybrid.Continuous(rtol=1e-9, atol=1e-9))).ok
