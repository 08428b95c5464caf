"""Rule 6 of the solution check: a surface slid on stays in the zero band.

Closed form: ``x' = -sigma`` on the surface ``s = x``. From ``x(0) = 0.5``
the motion reaches ``x = 0`` at ``t = 0.5`` and slides there (``sigma_eq =
0``, ``x' = 0``) to the end. A trace that says it slides on ``s`` while
``x = 5e-3`` (off the surface by 5000 times the check's zero band of
``side_band * event_tol = 1e-6``) has every sample on the equivalent flow
(``x' = 0`` keeps any ``x``): the re-integration alone accepts it, but a
Filippov sliding motion lies on its surface. It is the drift that continuous
run 3 of the evidence showed near U3's singularity (``|s|`` of ``gate_ca``
growing to 4.5e-3 while "sliding").
"""

import dataclasses

import numpy as np
import pytest

import hybrid


def _system():
    loc = hybrid.Location("on", flow=lambda t, x, p, sigma: np.array([-sigma[0]]),
                          surfaces=[lambda t, x, p: x[0]], surface_names=["s"])
    return hybrid.System([hybrid.Automaton("a", [loc])])


@pytest.fixture(scope="module")
def honest():
    tr = hybrid.simulate(_system(), [0.5], "on", (0.0, 2.0), semantics=hybrid.Continuous(),
                         t_eval=np.linspace(0.0, 2.0, 9))
    assert tr.status == "finished", tr.message
    assert len(tr.sliding) == 1 and tr.sliding[0].start == pytest.approx(0.5, abs=1e-7)
    return tr


def test_the_engines_sliding_is_a_solution(honest):
    check = hybrid.check_solution(_system(), honest)
    assert check.ok, check.message
    on = honest.t >= honest.sliding[0].start
    assert np.all(np.abs(honest.x[on, 0]) <= 1e-6)


def test_sliding_off_its_surface_is_a_side_violation(honest):
    x = honest.x.copy()
    on = honest.t >= honest.sliding[0].start
    x[on, 0] = 5e-3          # the equivalent flow x' = 0 keeps it: no residual
    start = float(honest.t[on][0])
    tr = dataclasses.replace(honest, x=x)
    # the pre-sliding segment now ends 5e-3 away from the honest state: only
    # the sliding samples are looked at below
    check = hybrid.check_solution(_system(), tr)
    assert not check.ok
    off = [v for v in check.violations if v.kind == "side" and v.t >= start]
    assert off and all("slid on" in v.detail for v in off), check.message
    assert len(off) == int(on.sum())
    # within the band it passes the rule (5e-7 < 1e-6)
    assert check.tolerances["side_band"] == pytest.approx(1e-6)
    x[on, 0] = 5e-7
    inside = hybrid.check_solution(_system(), dataclasses.replace(honest, x=x))
    assert not [v for v in inside.violations if v.kind == "side"], inside.message


def test_a_surface_that_jumps_off_zero_at_the_sliding_end_is_left_there(honest):
    # s = x + 0.5 [t >= 1.5]: the function jumps off zero at t = 1.5, where
    # the motion slides on it; a trace whose sliding ends at that sample is a
    # solution by rule 6, one that slides on past it is not
    def jump(t, x, p):
        return x[0] + (0.5 if t >= 1.5 else 0.0)
    loc = hybrid.Location("on", flow=lambda t, x, p, sigma: np.array([-sigma[0]]), surfaces=[jump],
                          surface_names=["s"])
    system = hybrid.System([hybrid.Automaton("a", [loc])])
    start = honest.sliding[0].start
    k = int(np.flatnonzero(honest.t == 1.5)[0])
    cut = dataclasses.replace(honest, t=honest.t[:k + 1], x=honest.x[:k + 1], j=honest.j[:k + 1],
                              modes=honest.modes[:k + 1],
                              sliding=[hybrid.trace.SlidingInterval("a", "s", start, 1.5)], status="stalled")
    ends = hybrid.check_solution(system, cut)
    assert not [v for v in ends.violations if v.kind == "side"], ends.message
    on = dataclasses.replace(cut, sliding=[hybrid.trace.SlidingInterval("a", "s", start, 2.0)])
    past = dataclasses.replace(honest, sliding=on.sliding)
    beyond = [v for v in hybrid.check_solution(system, past).violations if v.kind == "side"]
    assert [v.t for v in beyond] == [t for t in honest.t if t >= 1.5]
