"""Leader, disturbances, differentiator: closed forms and reproducibility."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from formation_model.differentiator import differentiator_rhs, leader_velocity_estimates
from formation_model.disturbance import Disturbance
from formation_model.leader import LeaderPath


def test_leader_closed_form_matches_integrated_unicycle():
    path = LeaderPath((1.0, -2.0, 0.3), [(4.0, 0.3, 0.0), (6.0, 0.25, 0.2), (3.0, 0.0, -0.1)])

    def rhs(t, q):
        _, _, _, v, w = path.state(t)
        return [math.cos(q[2]) * v, math.sin(q[2]) * v, w]

    ts = np.linspace(0.0, 15.0, 61)
    sol = solve_ivp(rhs, (0, 15), path.start, t_eval=ts, rtol=1e-11, atol=1e-12, max_step=0.05)
    got = path.states(ts)[:, :3]
    assert np.abs(got - sol.y.T).max() < 1e-7
    assert np.allclose([path.state(t)[:3] for t in ts], got, atol=1e-12, rtol=0)
    # after the last segment the leader rests
    assert path.state(20.0)[3:] == (0.0, 0.0)


def test_state_each_is_state_at_every_instant_bit_for_bit():
    # the reduction of a trace reads the leader where the model read it: state(), not states()
    segs = [(4.0, 0.3, 0.0), (6.0, 0.25, 0.2), (3.0, 0.0, -0.1)]
    path = LeaderPath((1.0, -2.0, 0.3), segs)
    ts = np.repeat(np.arange(0, 1600) * 0.01, [1 + (k % 7 == 0) for k in range(1600)])  # instants of jumps repeat
    want = np.array([path.state(t) for t in ts.tolist()])
    got = path.state_each(ts)
    assert np.array_equal(got, want)
    # a second path of the same definition reuses the table; its answer is a copy
    again = LeaderPath((1.0, -2.0, 0.3), segs).state_each(ts)
    again[:] = np.nan
    assert np.array_equal(path.state_each(ts), want)
    # another definition on the same grid is not mixed up with the first
    other = LeaderPath((1.0, -2.0, 0.4), segs)
    assert np.array_equal(other.state_each(ts), np.array([other.state(t) for t in ts.tolist()]))


def test_waypoints_are_visited():
    pts = [[0.0, 0.0], [2.0, 0.0], [2.0, 3.0], [-1.0, 3.0]]
    path = LeaderPath.from_waypoints(pts, speed=0.4, turn_rate=0.5)
    ends = np.cumsum(path.segments[:, 0])
    reached = path.states(ends)[:, :2]
    for p in pts[1:]:
        assert np.min(np.hypot(*(reached - p).T)) < 1e-12
    assert set(np.unique(path.segments[:, 1])) <= {0.0, 0.4}
    assert path.duration == pytest.approx(2 / 0.4 + 3 / 0.4 + 3 / 0.4 + 2 * (math.pi / 2) / 0.5)


def test_disturbance_reproducible_bounded_and_held():
    a = Disturbance(4, chi=0.2, rand_amp=0.1, rand_hold=0.5, duration=20.0, seed=7)
    b = Disturbance(4, chi=0.2, rand_amp=0.1, rand_hold=0.5, duration=20.0, seed=7)
    c = Disturbance(4, chi=0.2, rand_amp=0.1, rand_hold=0.5, duration=20.0, seed=8)
    t = np.linspace(0.0, 20.0, 4001)
    da, db, dc = a.at(t), b.at(t), c.at(t)
    assert np.array_equal(da, db) and not np.array_equal(da, dc)
    assert da.min() >= -0.2 and da.max() <= 0.3  # [-|chi|, |chi| + rand_amp]
    assert np.allclose(a(t[660]), da[660], rtol=0, atol=1e-15)
    rand = da - 0.2 * np.sin(t)[:, None, None]
    for k in range(40):          # the random part is constant on every hold interval
        block = rand[(t >= 0.5 * k) & (t < 0.5 * (k + 1))]
        assert np.ptp(block, axis=0).max() < 1e-12
    # independent draws per channel and follower, uniform on [0, 1): mean 1/2
    assert a.table.shape == (41, 2, 4) and abs(a.table.mean() - 0.5) < 0.1
    assert np.array_equal(a.table, np.random.default_rng(7).random((41, 2, 4)))


def _run_differentiator(path, alpha, beta, t_end):
    def rhs(t, z):
        s = path.state(t)
        d1, d2 = differentiator_rhs(z[:3, None], z[3:, None], np.array([[s[0]], [s[1]], [s[2]]]),
                                    alpha, beta)
        return np.concatenate((d1.ravel(), d2.ravel()))

    x0 = list(path.state(0.0)[:3]) + [0.0, 0.0, 0.0]
    ts = np.linspace(0.0, t_end, int(t_end * 100) + 1)
    sol = solve_ivp(rhs, (0.0, t_end), x0, t_eval=ts, rtol=1e-10, atol=1e-12)
    return ts, sol.y


def test_differentiator_converges_on_known_velocity():
    # Straight line at v_L = 0.3 m/s heading 0.5 rad: x_L' = 0.3 cos 0.5, y_L' = 0.3 sin 0.5.
    path = LeaderPath((0.0, 0.0, 0.5), [(20.0, 0.3, 0.0)])
    ts, y = _run_differentiator(path, alpha=2.0, beta=1.0, t_end=10.0)
    v_hat, w_hat = leader_velocity_estimates(y[3:])
    late = ts >= 4.0
    assert np.abs(y[3, late] - 0.3 * math.cos(0.5)).max() < 1e-4
    assert np.abs(y[4, late] - 0.3 * math.sin(0.5)).max() < 1e-4
    assert np.abs(v_hat[late] - 0.3).max() < 1e-4 and np.abs(w_hat[late]).max() < 1e-4
    assert np.abs(v_hat[ts <= 0.5] - 0.3).max() > 0.1  # it does start from zero


def test_differentiator_turn_rate_on_arc():
    # Arc at v_L = 0.3, omega_L = 0.1: theta_L' = 0.1 exactly; x_L'' bounded by v omega = 0.03.
    path = LeaderPath((0.0, 0.0, 0.0), [(30.0, 0.3, 0.1)])
    ts, y = _run_differentiator(path, alpha=2.0, beta=1.0, t_end=20.0)
    v_hat, w_hat = leader_velocity_estimates(y[3:])
    late = ts >= 8.0
    assert np.abs(w_hat[late] - 0.1).max() < 1e-4
    assert np.abs(v_hat[late] - 0.3).max() < 0.01  # eta_bar = 0.05 of the paper scenario covers it
