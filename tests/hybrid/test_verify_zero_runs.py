"""The solution check where a surface sits at zero on two samples in a row.

A crossing located at one sample and a sliding start at the next leave no
sample on the side the motion took between them; the check must not carry
the side of the samples before the crossing over that interval.

Closed form: ``x' = a(t) - sigma`` with ``a(t) = 1.5 - t`` and the surface
``s = x`` from ``x(0) = -0.1``. On side -1, ``x`` reaches 0 at ``t_1 = 2.5 -
sqrt(6.05)`` where both side rates are positive (a crossing); on side +1,
``x' = 0.5 - t`` brings it back to 0 at ``t_2 = 1 - t_1``, where the sides
point at each other: sliding with ``sigma_eq = a(t)`` until ``a`` leaves
``(-1, 1)`` at ``t = 2.5``.
"""

import math

import numpy as np

import hybrid


def _flow(t, x, p, sigma):
    return np.array([1.5 - t - sigma[0]])


def _s(t, x, p):
    return x[0]


def test_a_crossing_then_a_sliding_start_with_no_sample_between():
    a = hybrid.Automaton("a", [hybrid.Location("on", flow=_flow, surfaces=[_s], surface_names=["s"])])
    tr = hybrid.simulate(a, [-0.1], "on", (0.0, 2.0), semantics=hybrid.Continuous(),
                         t_eval=np.array([0.0, 1.0, 2.0]))
    assert tr.status == "finished", tr.message
    t1 = 2.5 - math.sqrt(6.05)
    t2 = 1.0 - t1
    near = [float(tr.t[np.argmin(np.abs(tr.t - tt))]) for tt in (t1, t2)]
    assert abs(near[0] - t1) < 1e-7 and abs(near[1] - t2) < 1e-7
    # no sample strictly between the crossing and the sliding start
    assert not np.any((tr.t > near[0] + 1e-9) & (tr.t < near[1] - 1e-9))
    assert [iv.start for iv in tr.sliding] == [near[1]]
    check = hybrid.check_solution(hybrid.System(a), tr)
    assert check.ok, check.message


EPS = 1e-9      # s = EPS y stays in the zero band (side_band * event_tol = 1e-6) for |y| <= 1


def _band_system():
    # x' = 10 sigma, y' = sigma on the surface s = EPS y: a motion that the
    # samples cannot place on a side, so each piece between two of them may
    # use either
    loc = hybrid.Location("on", flow=lambda t, x, p, sigma: np.array([10.0 * sigma[0], sigma[0]]),
                          surfaces=[lambda t, x, p: EPS * x[1]], surface_names=["s"])
    return hybrid.System([hybrid.Automaton("a", [loc])])


def _hand_trace(system, x_end):
    """Samples at t = 0, 1, 2 of side -1 then side +1 (closed form), all in the
    zero band, on a trace the engine made (its semantics and layout)."""
    import dataclasses
    tr = hybrid.simulate(system, [0.0, 0.0], "on", (0.0, 2.0), semantics=hybrid.Continuous())
    fields = {f.name: getattr(tr, f.name) for f in dataclasses.fields(tr)}
    fields.update(t=np.array([0.0, 1.0, 2.0]), j=np.zeros(3, dtype=int),
                  x=np.array([[0.0, 0.0], [-10.0, -1.0], x_end]), modes=np.zeros((3, 1), dtype=int),
                  events=[], sliding=[], status="finished")
    return hybrid.Trace(**fields)


def test_a_side_change_at_a_sample_inside_a_run_on_the_surface():
    # Before, the run of three samples on the surface was one segment with one
    # side tried for all of it, and this honest motion (side -1 on [0, 1],
    # side +1 on [1, 2]: the engine stores a sample at every stop, so a side
    # changes only at a sample) failed with a residual of 1e7 units. It is
    # what continuous run 5 of the evidence did at 21.2126 s.
    system = _band_system()
    check = hybrid.check_solution(system, _hand_trace(system, [0.0, 0.0]))
    assert check.ok, check.message
    # a piece that neither side explains still fails: x(2) = 5 is neither -20 nor 0
    bad = hybrid.check_solution(system, _hand_trace(system, [5.0, 0.0]))
    assert not bad.ok and bad.counts["residual"] >= 1
