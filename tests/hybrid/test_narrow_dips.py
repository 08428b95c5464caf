"""A surface that dips across zero between two solver steps is not missed.

``solve_ivp`` looks for events only by the sign of the event functions at its
step nodes (scipy's documented limitation), and its step size is set by the
state's error control alone: a surface that is a steep function of a smooth
state (the avoidance gate of eq. 19 as the meeting point nears the robot)
can cross zero and come back inside one step. The engine probes its watched
functions at the trace's sample times inside each step (hybrid/engine.py,
Probes), so no crossing is missed at the resolution of the stored samples.
"""

import numpy as np

import hybrid


def _dip(t, x, p):
    # negative exactly for 4.9 < x[0] < 5.1 (closed form): a 0.2 s dip for x' = 1
    return (x[0] - 5.0) ** 2 - 0.01


def _flow(t, x, p, sigma):
    # x[0] is a clock; x[1] integrates the side, so y(T) tells which sides were used
    return np.array([1.0, sigma[0]])


def test_a_dip_inside_one_solver_step_is_crossed_twice():
    a = hybrid.Automaton("a", [hybrid.Location("on", flow=_flow, surfaces=[_dip], surface_names=["dip"])])
    t_eval = np.linspace(0.0, 10.0, 1001)
    tr = hybrid.simulate(a, [0.0, 0.0], "on", (0.0, 10.0), semantics=hybrid.Continuous(), t_eval=t_eval)
    assert tr.status == "finished", tr.message
    # closed form: y(10) = 10 - 2 * 0.2 (side -1 on the 0.2 s of the dip); 10 if the dip is missed
    assert abs(tr.x[-1, 1] - 9.6) <= 1e-6
    # and the check agrees that the trace is a solution of its declaration
    check = hybrid.check_solution(hybrid.System(a), tr)
    assert check.ok, check.message


def test_a_bracket_lost_to_round_off_is_not_an_event():
    # The probes compare values interpolated at many points at once; the root
    # finder interpolates its ends one by one. Where a value sits at round-off
    # from zero the two may disagree in sign: no bracket, no event (before:
    # brentq's ValueError ended the run, run 14 of the default report).
    from hybrid.continuous import _brent

    def interp(t):
        return np.array([t])

    def same_sign(t, y):
        return 1e-300 + y[0] ** 2

    assert _brent(same_sign, interp, -1.0, 1.0) is None

    def crossing(t, y):
        return y[0] - 0.25

    assert abs(_brent(crossing, interp, 0.0, 1.0) - 0.25) <= 1e-15
