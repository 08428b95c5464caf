"""A surface slid on that jumps off zero inside a segment ends the sliding
there (``hybrid/engine.py``, Sliding).

Closed form: a clock ``x0`` and ``y' = -sigma`` with the surface ``s = y -
H(t - 1) / 2`` (``H`` the unit step). From ``(0, 0)`` the sides point at
each other: sliding at ``y = 0`` with ``sigma_eq = 0``. At ``t = 1`` the
surface jumps to ``y - 1/2``: the state is off it, ``s < 0``, so ``sigma =
-1``, ``y' = 1`` and ``y`` reaches ``1/2`` at ``t = 3/2``, where it slides
again: ``y(2) = 1/2``. The jump leaves ``ds/dt`` and the equivalent value as
they were, so the exit event (``sigma_eq`` leaving ``[-1, 1]``) never
fires: before, the motion "slid" on at ``y = 0`` with the surface 0.5 away
(in the continuous evidence, ``gate_ca`` of run 0 slid on at ``s = 0.293``
after ``gamma`` jumped from ``-k pi`` to 0 inside a step). The closed form
is the witness here: ``hybrid.check_solution`` differentiates surfaces by
probes along the flow, which straddle a jump in time within a probe step
of it (its re-integration of the last sliding sample before ``t = 1`` is
off by 1e-2), so a surface discontinuous in time is outside what it checks.
"""

import numpy as np
import pytest

import hybrid


def _automaton():
    loc = hybrid.Location("on", flow=lambda t, x, p, sigma: np.array([1.0, -sigma[0]]),
                          surfaces=[lambda t, x, p: x[1] - (0.5 if t >= 1.0 else 0.0)], surface_names=["s"])
    return hybrid.Automaton("a", [loc])


def test_the_sliding_ends_where_its_surface_jumps_off_the_state():
    a = _automaton()
    tr = hybrid.simulate(a, [0.0, 0.0], "on", (0.0, 2.0), semantics=hybrid.Continuous(),
                         t_eval=np.linspace(0.0, 2.0, 41))
    assert tr.status == "finished", tr.message
    assert [iv.start for iv in tr.sliding] == [0.0, pytest.approx(1.5, abs=1e-6)]
    assert tr.sliding[0].end == pytest.approx(1.0, abs=1e-9) and tr.sliding[1].end == 2.0
    assert tr.x[-1, 1] == pytest.approx(0.5, abs=1e-6)
    assert tr.stats["off_surface_exits"] == 1
    # y = 0 up to the jump, then t - 1 up to 1/2, at every stored sample
    assert np.allclose(tr.x[:, 1], np.clip(tr.t - 1.0, 0.0, 0.5), atol=1e-6)
