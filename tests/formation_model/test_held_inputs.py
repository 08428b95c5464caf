"""Held inputs are integrated exactly over a sample (sampled data, issue 16.2).

One sample ``[t_k, t_{k+1})`` of the zero-order hold integrates the control
*and* the held part of the disturbance with the values held on that interval,
in every RK4 stage. Before, the last stage of a sample that ends on a hold
boundary read the next interval's disturbance: an ``O(h dd v)`` error of
about 1e-4 m every tenth sample. The reference here is the closed form of a
unicycle with constant ``v``, ``omega`` and piecewise-constant ``d_1``,
``d_2`` (eq. 1 with ``chi = 0``).
"""

import math

import numpy as np
import pytest

import hybrid
from formation_model import FormationModel, scenario
from formation_model.disturbance import hold_index

V, OMEGA = 0.5, 0.05          # [m/s], [rad/s]: small omega keeps RK4's own error near round-off


def _unicycle_closed_form(pose, v, omega, d1, d2, dt):
    """Eq. 1 with constant inputs over ``dt``: ``theta' = (1 + d2) omega``,
    ``x' = (1 + d1) v cos theta``, ``y' = (1 + d1) v sin theta``."""
    x, y, th = pose
    w = (1.0 + d2) * omega
    th1 = th + w * dt
    r = (1.0 + d1) * v / w
    return np.array([x + r * (math.sin(th1) - math.sin(th)), y - r * (math.cos(th1) - math.cos(th)), th1])


def _drive(model):
    """One location, no edges: constant ``v``, ``omega`` and the model's held disturbance."""
    n = model.n

    def control(t, x, p, modes, sigma):
        return np.concatenate((np.full((2, n), [[V], [OMEGA]]), model.disturbance.held_at(t)))

    a = hybrid.Automaton("drive", [hybrid.Location("go")])
    return hybrid.System([a], control=control, plant=model.plant)


@pytest.mark.parametrize("t_end", [0.35, 1.0])
def test_unicycle_with_held_disturbance_matches_closed_form(t_end):
    sc = scenario.load("paper", overrides={"chi": 0.0, "duration": t_end})
    rec = sc.record()
    model = FormationModel(rec)
    n = model.n
    x0 = model.initial_state()
    tr = hybrid.simulate(_drive(model), x0, "go", (0.0, t_end), params=rec,
                         semantics=hybrid.Sampled(ts=rec["t_s"]))
    assert tr.status == "finished"
    hold, table = model.disturbance.hold, model.disturbance.held
    # the holds change at samples: 0.1 = 10 t_s (0.3 // 0.1 == 2.0 in floating point)
    bounds = [m * hold for m in range(int(round(t_end / hold)) + 1)] + [t_end]
    for i in range(n):
        pose = x0[[i, n + i, 2 * n + i]]
        for a, b in zip(bounds[:-1], bounds[1:]):
            if b <= a:
                continue
            d1, d2 = table[int(round(a / hold)), :, i]
            pose = _unicycle_closed_form(pose, V, OMEGA, d1, d2, b - a)
        got = tr.x[-1, [i, n + i, 2 * n + i]]
        np.testing.assert_allclose(got, pose, rtol=0, atol=1e-14)


def test_hold_index_snaps_a_sample_on_a_boundary_to_the_new_interval():
    # 0.3 // 0.1 == 2 in floating point, yet 0.3 = 30 * 0.01 starts interval 3
    assert 0.3 // 0.1 == 2.0
    assert hold_index(30 * 0.01, 0.1, 100) == 3
    assert hold_index(0.2999, 0.1, 100) == 2
    assert hold_index(np.array([0.0, 0.1, 0.29999, 0.3, 0.35, 9.0]), 0.1, 10).tolist() == [0, 1, 2, 3, 3, 9]


def test_the_left_limit_of_a_break_is_in_the_interval_before_it():
    # hybrid evaluates the last stages of a piece BREAK_LEFT before its break:
    # the disturbance's snapping must not carry that instant into the next interval
    from formation_model.disturbance import HOLD_SNAP
    assert HOLD_SNAP < hybrid.engine.BREAK_LEFT
    for m in (1, 3, 7, 599):
        b = m * 0.1
        assert hold_index(b - hybrid.engine.BREAK_LEFT * max(1.0, b), 0.1, 700) == m - 1
        assert hold_index(b, 0.1, 700) == m
