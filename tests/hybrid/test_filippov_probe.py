"""Side rates and equivalent values near a kink of a surface function (hybrid/filippov.py).

Closed form: ``x0' = 1 + sigma/2``, ``x1' = -sigma`` and the surface
``s = x1 + K max(0, x0 - C)`` (its rate jumps where ``x0`` reaches ``C``,
a declared kink). From ``s > 0`` the motion reaches ``s = 0`` at ``t = A``
with ``x0 = C - delta``; both sides point to the surface there, so it slides
with ``sigma_eq = 0`` (``x0' = 1``) until ``x0 = C`` at ``t_k = A + delta``;
beyond the kink ``ds/dt = -sigma + K (1 + sigma/2) > 0`` on both sides and
it leaves on the ``+`` side: ``x(T) = (C + 1.5 (T - t_k), -(T - t_k))``.

A probe of the rates that reaches the kink for some ``sigma`` and not for
others (the central differences of 1e-6 relative that the engine used
before) makes the flow look non-affine in ``sigma``: for ``delta`` between
4e-7 and 1e-5 the sliding decision failed 50 times and the run ended
``stalled``.
"""

import numpy as np
import pytest

import hybrid

C, K, A, T = 1.0, 50.0, 0.5, 2.0


def _flow(t, x, p, sigma):
    return np.array([1.0 + 0.5 * sigma[0], -sigma[0]])


def _surface(t, x, p):
    return x[1] + K * max(0.0, x[0] - C)


def _kinks(t, x, p):
    return np.array([x[0] - C])


@pytest.mark.parametrize("delta", np.geomspace(1e-9, 1e-5, 9))
def test_a_kink_just_past_the_surface_slides_then_leaves(delta):
    loc = hybrid.Location("on", flow=_flow, surfaces=[_surface], kinks=_kinks)
    x0 = [C - delta - 1.5 * A, A]
    tr = hybrid.simulate(hybrid.Automaton("a", [loc]), x0, "on", (0.0, T),
                         semantics=hybrid.Continuous(rtol=1e-8, atol=1e-8))
    assert tr.status == "finished", tr.message
    t_k = A + delta
    exact = np.array([C + 1.5 * (T - t_k), -(T - t_k)])
    # the exit at the kink is located on the interpolant of a step across
    # it: within about 1e-6 s of t_k, so within ~1e-6 of the closed form
    assert np.abs(tr.x[-1] - exact).max() <= 5e-6

