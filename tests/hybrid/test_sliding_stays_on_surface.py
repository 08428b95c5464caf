"""A sliding motion stays on its surface where the surface curves fast.

Closed form: state ``(x, y, z)``, flow ``(1, -sigma, 0)`` and the surface
``s = y - A sin(W x)``. From ``(0, 0, Z)`` the sides point at each other
(``ds/dt = -sigma - A W cos(W x)`` with ``A W = 0.5``): the motion slides
with ``sigma_eq = -A W cos(W x)`` and ``y = A sin(W x)`` for all time.

The equivalent value comes from differences of ``s`` along the flow, with a
step relative to ``max|x| = Z``. A central difference of order 2 errs there
by ``h^2 A W^3 / 6`` in the rate: with ``Z = 1000`` (``h = 1e-3``) the motion
drifted off its surface by ``h^2 A W^2 / 6 = 8e-6`` (measured 8.3e-6), past
the check's zero band (1e-6) of rule 6. It is what the sliding motions on
``gate_ca`` did in the continuous evidence (run 0 at 19.72 s: a rate error
of 0.012 out of 640, ``|s|`` 2e-5 after 2 ms, 5e-4 after 40 ms).
"""

import numpy as np

import hybrid

A, W, Z = 5e-3, 100.0, 1000.0


def _automaton():
    loc = hybrid.Location("on", flow=lambda t, x, p, sigma: np.array([1.0, -sigma[0], 0.0]),
                          surfaces=[lambda t, x, p: x[1] - A * np.sin(W * x[0])], surface_names=["s"])
    return hybrid.Automaton("a", [loc])


def test_sliding_on_a_fast_curving_surface_stays_on_it():
    a = _automaton()
    tr = hybrid.simulate(a, [0.0, 0.0, Z], "on", (0.0, 10.0), semantics=hybrid.Continuous(),
                         t_eval=np.linspace(0.0, 10.0, 101))
    assert tr.status == "finished", tr.message
    assert [(iv.start, iv.end) for iv in tr.sliding] == [(0.0, 10.0)]
    # the closed form: x = t, y = A sin(W t)
    assert np.allclose(tr.x[:, 0], tr.t, atol=1e-8)
    assert np.max(np.abs(tr.x[:, 1] - A * np.sin(W * tr.t))) < 1e-7
    check = hybrid.check_solution(hybrid.System(a), tr)
    assert check.ok, check.message
