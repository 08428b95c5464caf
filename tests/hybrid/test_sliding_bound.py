"""The sliding vector field is Filippov's convex combination, bounded by the sides' flows.

Closed form: a clock ``x0`` and ``x1' = -sigma (z - x0)`` with the surface
``s = x1 + k x0``, so ``ds/dt = k - sigma (z - x0)`` and the equivalent value
``sigma_eq = k / (z - x0)`` grows without bound as ``x0 -> z``. The motion
slides from where it reaches the surface until ``sigma_eq = 1`` at ``x0 = z -
k`` (``x1 = -k (z - k)``), then leaves on the ``+`` side (``x1' = -(z -
x0)``). The solver's stages beyond the exit used to evaluate the
extrapolated ``sigma_eq`` (unbounded, then of the other sign past ``z``), so
the step across the exit passed for sliding and the run slid to its end.
"""

import numpy as np

import hybrid

K, Z, T = 0.1, 1.0, 2.0


def _flow(t, x, p, sigma):
    return np.array([1.0, -sigma[0] * (Z - x[0])])


def _surface(t, x, p):
    return x[1] + K * x[0]


def test_the_exit_where_sigma_eq_diverges_is_located():
    loc = hybrid.Location("on", flow=_flow, surfaces=[_surface])
    tr = hybrid.simulate(hybrid.Automaton("a", [loc]), [0.0, 0.05], "on", (0.0, T),
                         semantics=hybrid.Continuous(rtol=1e-8, atol=1e-8))
    assert tr.status == "finished", tr.message
    (slide,) = tr.sliding
    t_exit = Z - K
    assert abs(slide.end - t_exit) <= 1e-6
    exact = -K * t_exit - ((T - t_exit) - (T ** 2 - t_exit ** 2) / 2)
    assert abs(tr.x[-1, 1] - exact) <= 1e-6
