"""A sliding motion whose equivalent value jumps out of ``[-1, 1]`` at another
agent's event leaves the sliding set there.

Closed form: two relays in one family. Agent B, ``x_B' = 1 - t`` from
``x_B(0) = -0.45``, crosses its surface ``s_B = x_B`` at ``t = 1 -+ sqrt(0.1)``
(its flow does not depend on its side). Agent A, ``x_A' = a - sigma_A`` with
``a = 1 + 0.5 sigma_B`` on ``s_A = x_A``, reaches its surface from
``x_A(0) = 0.2`` at ``t = 0.4`` and slides with ``sigma_eq = a = 0.5``. At B's
first crossing the equivalent value jumps to 1.5: no sliding motion; A leaves
on its ``+`` side (``x_A' = 0.5``), turns back at B's second crossing
(``x_A' = -0.5``) and reaches its surface again at ``1 + 3 sqrt(0.1)``, where
it slides to the end.

The exit function ``1 - |sigma_eq|`` is already negative at the restart after
B's crossing, so it never changes sign: before the engine re-read the sliding
set at every restart, A slid on with the clipped field, and stood still at
``x_A = sqrt(0.1)`` after B's second crossing instead of coming back.
"""

import math

import numpy as np

import hybrid

T = 2.5
R = math.sqrt(0.1)
T_B = (1.0 - R, 1.0 + R)          # B's crossings
T_BACK = 1.0 + 3.0 * R            # A back on its surface


def _flow(t, x, p, modes, sigma):
    a = 1.0 + 0.5 * sigma[1, 0]
    return np.array([a - sigma[0, 0], 1.0 - t])


def _system():
    fam = hybrid.Automaton("relay", [hybrid.Location("on", surfaces=[lambda t, x, p: x],
                                                     surface_names=["x"])], copies=2)
    return hybrid.System(fam, flow=_flow)


def _x_a(t):
    """The closed form of A's state."""
    if t <= 0.4:
        return 0.2 - 0.5 * t
    if t <= T_B[0]:
        return 0.0
    if t <= T_B[1]:
        return 0.5 * (t - T_B[0])
    return max(0.0, R - 0.5 * (t - T_B[1]))


def test_sliding_ends_where_the_equivalent_value_jumps_out_at_another_agents_event():
    sem = hybrid.Continuous(rtol=1e-9, atol=1e-12)
    tr = hybrid.simulate(_system(), [0.2, -0.45], "on", (0.0, T), semantics=sem)
    assert tr.status == "finished", tr.message
    want = np.array([_x_a(t) for t in tr.t])
    assert np.max(np.abs(tr.x[:, 0] - want)) < 1e-7
    slides = [(s.start, s.end) for s in tr.sliding if s.agent == "relay[0]"]
    assert len(slides) == 2
    assert abs(slides[0][0] - 0.4) < 1e-7 and abs(slides[0][1] - T_B[0]) < 1e-7
    assert abs(slides[1][0] - T_BACK) < 1e-7
    assert tr.stats["restart_exits"] == 1
    assert hybrid.check_solution(_system(), tr).ok




def test_a_surface_slid_on_that_is_off_zero_at_a_restart_is_left_on_the_side_of_its_sign():
    # The rule at a segment start, on the engine's own state: sliding on
    # s = x at x = -0.3 (the surface function jumped off zero where the
    # integration stopped for something else: gate_ca where gamma changes
    # sign, in continuous run 7 of the evidence), with an equivalent value
    # inside [-1, 1]. Before, the motion stayed "sliding" 0.3 away from its
    # surface; then its side was set from sigma_eq (+1) against the surface's
    # sign, a wrong side that no side function watches.
    from hybrid.continuous import _Continuous
    from hybrid.engine import _Run
    loc = hybrid.Location("on", flow=lambda t, x, p, sigma: np.array([0.5 - sigma[0]]),
                          surfaces=[lambda t, x, p: x[0]], surface_names=["x"])
    system = hybrid.System([hybrid.Automaton("a", [loc])])
    r = _Run(system, {}, hybrid.Continuous(), (0.0, 1.0), [0])
    eng = _Continuous(r, False)
    eng.sliding.append((0, 0))
    r.open_slide((0, 0), 0.0)
    x = np.array([-0.3])
    assert abs(eng._slide(0.5, x)[0][0]) <= 1.0
    eng.leave_outside(0.5, x)
    assert eng.sliding == [] and r.sigma[0, 0] == -1.0

