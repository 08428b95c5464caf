"""Relay system x' = -sign(x) + a sin t: reaching time, sliding, exit."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import hybrid
from hybrid_systems import relay


def reaching_time(x0, a):
    """Before the surface, x = x0 - t + a (1 - cos t): the root of that."""
    return brentq(lambda t: x0 - t + a * (1 - math.cos(t)), 1e-9, 10.0, xtol=1e-15)


def test_reaching_time_and_staying_on_surface():
    tr = hybrid.simulate(relay(0.5), [1.0], "on", (0.0, 20.0))
    assert tr.status == "finished"
    t_r = reaching_time(1.0, 0.5)
    assert len(tr.sliding) == 1
    s = tr.sliding[0]
    assert s.surface == "x" and s.agent == "relay"
    assert s.start == pytest.approx(t_r, rel=1e-8)
    assert s.end == 20.0                        # |0.5 sin t| < 1: never leaves
    after = tr.t > t_r + 1e-6
    assert np.max(np.abs(tr.x[after, 0])) < 1e-9
    assert tr.stats["nfev"] < 400


def test_sliding_exit_when_equivalent_value_leaves_unit_interval():
    # sigma_eq = 1.5 sin t leaves [-1, 1] at sin t = 2/3
    tr = hybrid.simulate(relay(1.5), [0.2], "on", (0.0, 2.0))
    first = tr.sliding[0]
    assert first.start == pytest.approx(reaching_time(0.2, 1.5), rel=1e-8)
    assert first.end == pytest.approx(math.asin(2 / 3), rel=1e-8)
    # after leaving on the + side: x = 1.5(cos t_e - cos t) - (t - t_e)
    te = math.asin(2 / 3)
    k = np.searchsorted(tr.t, 1.2)
    t = tr.t[k]
    assert tr.x[k, 0] == pytest.approx(1.5 * (math.cos(te) - math.cos(t)) - (t - te), abs=1e-8)


def test_filippov_needs_far_fewer_evaluations_than_chattering():
    fil = hybrid.simulate(relay(0.5), [1.0], "on", (0.0, 3.0))
    naive = hybrid.simulate(relay(0.5), [1.0], "on", (0.0, 3.0),
                            semantics=hybrid.Continuous(sliding="none", rtol=1e-4, atol=1e-4))
    assert naive.sliding == []
    assert naive.stats["nfev"] > 50 * fil.stats["nfev"]
    # the naive run chatters about the surface but stays within its tolerance band
    assert np.max(np.abs(naive.x[naive.t > 2.0, 0])) < 1e-2


def test_boundary_layer_stays_inside_layer():
    w = 1e-2
    tr = hybrid.simulate(relay(0.5), [1.0], "on", (0.0, 5.0),
                         semantics=hybrid.Continuous(sliding="boundary_layer", boundary_width=w))
    # in the layer x' = -x/w + 0.5 sin t, so |x| <= 0.5 w after the transient
    assert np.max(np.abs(tr.x[tr.t > 3.0, 0])) <= 0.5 * w + 1e-9
    assert tr.semantics["sliding"] == "boundary_layer"


def test_two_surfaces_sliding_at_once():
    """Two decoupled relays in one location: both slide, each at its own time."""
    loc = hybrid.Location("on", flow=lambda t, x, p, s: [-s[0] + 0.5, -s[1] - 0.2],
                          surfaces=[lambda t, x, p: x[0], lambda t, x, p: x[1]],
                          surface_names=["x0", "x1"])
    tr = hybrid.simulate(hybrid.Automaton("r2", [loc]), [1.0, -0.4], "on", (0.0, 5.0))
    starts = {s.surface: s.start for s in tr.sliding}
    assert starts["x0"] == pytest.approx(1.0 / 0.5, rel=1e-8)     # x0' = -0.5
    assert starts["x1"] == pytest.approx(0.4 / 0.8, rel=1e-8)     # x1' = +0.8
    assert np.max(np.abs(tr.x[-1])) < 1e-9


def test_surface_function_with_a_jump_is_crossed_not_stalled():
    """s jumps from +1 to -1 at t = 1: x' = sigma gives x = t, then 2 - t."""
    loc = hybrid.Location("on", flow=lambda t, x, p, s: [s[0]],
                          surfaces=[lambda t, x, p: 1.0 if t < 1.0 else -1.0])
    tr = hybrid.simulate(hybrid.Automaton("jump", [loc]), [0.0], "on", (0.0, 2.0))
    assert tr.status == "finished"
    assert tr.x[-1, 0] == pytest.approx(0.0, abs=1e-8)
    assert tr.sliding == []


def test_two_surfaces_reached_at_the_same_instant_both_slide():
    """x_i' = -sign(x_i) + b_i from x_i(0) = 1 - b_i: both reach 0 at t = 1
    (solve_ivp reports one terminal event per step; the other must not be
    left on its old side) and slide with sigma_eq = b_i afterwards."""
    b = np.array([0.0, 0.5])
    fam = hybrid.Automaton("r", [hybrid.Location("on", surfaces=[lambda t, x, p: x])], copies=2)
    sys_ = hybrid.System(fam, flow=lambda t, x, p, m, s: -s[:, 0] + b)
    tr = hybrid.simulate(sys_, 1.0 - b, "on", (0.0, 3.0))
    assert tr.status == "finished"
    assert sorted(iv.agent for iv in tr.sliding) == ["r[0]", "r[1]"]
    assert all(iv.start == pytest.approx(1.0, rel=1e-9) and iv.end == 3.0 for iv in tr.sliding)
    assert np.max(np.abs(tr.x[-1])) < 1e-9


def test_equivalent_sigma_of_a_relay_family_in_closed_form():
    """x_i' = -sigma_i + b_i sin(t) on x = 0: ds_i/dt = 0 gives sigma_eq_i =
    b_i sin(t) (central differences of s = x are exact for this affine flow,
    up to round-off), and the sliding field is 0. A probe plan passed in
    gives the bits computed without one."""
    from hybrid.filippov import equivalent_sigma, probe_plan
    b = np.array([0.3, -0.8, 0.5])
    fam = hybrid.Automaton("r", [hybrid.Location("on", surfaces=[lambda t, x, p: x])], copies=3)
    sys_ = hybrid.System(fam, flow=lambda t, x, p, m, s: -s[:, 0] + b * np.sin(t))

    def rhs(t, x, modes, sigma):
        return sys_.rhs(t, x, {}, modes, sigma)
    t, x, modes, sigma = 0.7, np.zeros(3), np.zeros(3, dtype=np.int64), np.ones((3, 1))
    for sliding in ([(1, 0)], [(0, 0), (2, 0)], [(0, 0), (1, 0), (2, 0)]):
        seq, f, ok = equivalent_sigma(sys_, {}, rhs, t, x, modes, sigma, sliding)
        assert ok
        keys = [a for a, _ in sliding]
        assert seq == pytest.approx(b[keys] * math.sin(t), rel=1e-8)
        assert np.max(np.abs(f[keys])) < 1e-9
        again = equivalent_sigma(sys_, {}, rhs, t, x, modes, sigma, sliding,
                                 plan=probe_plan(sys_, modes, sliding))
        assert again[0].tobytes() == seq.tobytes() and again[1].tobytes() == f.tobytes()
