"""U3's declared time scale bounds how fast the meeting point moves U3
(contract rule 8, ``avoidance.time_scale``), where participants fade in or out.

The meeting point of section 3.4, written out here from its definition
(the mean of the follower and its participants, each weighted by
``clip((r_exit - d_ij) / meeting_band, 0, 1)``): ``c - p_i = sum_j w_j (p_j
- p_i) / (1 + sum_j w_j)``. A follower moving at the speed bound ``v_max (1
+ d_max)`` in any direction among static obstacles turns the bearing of
that offset and changes its length at the rates their central differences
give; the declared scale must satisfy ``|d gamma_bar / dt| <= 1 / tau`` and,
where U3's gain is not saturated (``d_c`` above ``v_max (1 + d_max) /
(omega_max den - rho_2)``), ``|d d_c / dt| / d_c <= 1 / tau``. Before, the
scale ``d_c / (2 v_max (1 + d_max))`` was short of the fading band's rate
(in run 11 of the continuous evidence the meeting point moved 0.09 m in 3.3
ms and one solver step of 6 ms left the trace 2835 tolerances off).
"""

import numpy as np
import pytest

from formation_model import FormationModel, scenario
from formation_model.constants import denominator

FOLLOWER = (-5.0, 0.0, 0.3)          # the leader starts 5 m away, beyond r_exit
V_MAX, D_MAX, R_EXIT, BAND, OMEGA_MAX, RHO_2, D_MIN = 2.0, 0.2, 0.7, 0.05, 20.0, 0.1, -0.1
SPEED = V_MAX * (1 + D_MAX)
D_SAT = SPEED / (OMEGA_MAX * denominator(D_MIN, True) - RHO_2)


def _model(obstacles):
    sc = scenario.from_dict({"base": "paper", "robots": [list(FOLLOWER)], "obstacles": obstacles,
                             "params": {"delta": [1.0], "delta_tilde": [1.2], "lambda": [0.5], "Lambda": [R_EXIT],
                                        "meeting_band": BAND, "v_max": V_MAX, "d_max": D_MAX,
                                        "omega_max": OMEGA_MAX, "rho_2": RHO_2, "d_min": D_MIN},
                             "variants": {"denominator": "literal"}})
    return FormationModel(sc.record())


def _offset(p, obstacles):
    """``c - p_i`` of the follower at ``p`` (section 3.4, the definition)."""
    u = np.asarray(obstacles, dtype=float) - p
    w = np.clip((R_EXIT - np.hypot(u[:, 0], u[:, 1])) / BAND, 0.0, 1.0)
    return (w[:, None] * u).sum(axis=0) / (1.0 + w.sum())


def _rates(obstacles, h=1e-8):
    """Largest bearing rate [rad/s] and relative rate of ``d_c`` [1/s] over
    73 directions of motion at the speed bound, and ``d_c`` [m]."""
    p = np.array(FOLLOWER[:2])
    c = _offset(p, obstacles)
    turn = grow = 0.0
    for a in np.linspace(0, 2 * np.pi, 73):
        step = h * SPEED * np.array([np.cos(a), np.sin(a)])
        fwd, back = _offset(p + step, obstacles), _offset(p - step, obstacles)
        dphi = np.angle(complex(*fwd) / complex(*back))
        turn = max(turn, abs(dphi) / (2 * h))
        grow = max(grow, abs(np.hypot(*fwd) - np.hypot(*back)) / (2 * h) / np.hypot(*c))
    return turn, grow, np.hypot(*c)


def _tau(obstacles):
    model = _model(obstacles)
    return model.t_avoidance(0.0, model.initial_state(), None)[0]


def _at(d, angle):
    return [FOLLOWER[0] + d * np.cos(angle), FOLLOWER[1] + d * np.sin(angle)]


@pytest.mark.parametrize("in_band", [0.66, 0.675, 0.69])
def test_the_scale_bounds_the_meeting_point_while_one_participant_fades(in_band):
    obstacles = [_at(0.5, 0.0), _at(in_band, 2.0)]
    turn, grow, d_c = _rates(obstacles)
    tau = _tau(obstacles)
    assert d_c > D_SAT                      # the gain is not saturated: both rates count
    assert max(turn, grow) * tau <= 1.0
    # the fading term is what bounds it: d_c / (2 V) alone is too long here
    assert max(turn, grow) * d_c / (2 * SPEED) > 1.0


def test_the_last_participant_fading_out_keeps_the_bearing_smooth():
    # alone in the band 0.1 mm from the exit radius: d_c ~ 1.4e-3 m (the
    # gain saturated) but the bearing is the participant's
    obstacles = [_at(R_EXIT - 1e-4, 1.0)]
    turn, grow, d_c = _rates(obstacles)
    tau = _tau(obstacles)
    assert d_c < D_SAT and turn * tau <= 1.0
    assert tau == pytest.approx((R_EXIT - 1e-4) / (2 * SPEED), rel=1e-9)   # the participant's bearing
    assert d_c / (2 * SPEED) < tau / 100     # the old scale, ~500x shorter, vanished at the radius


def test_the_scale_vanishes_where_the_pulls_cancel():
    # two participants in the band, opposite and nearly equal: the meeting
    # point 1e-5 m from the robot and its bearing turning fast
    obstacles = [_at(0.68, 0.3), _at(0.68 + 1e-5, 0.3 + np.pi)]
    turn, grow, d_c = _rates(obstacles, h=1e-10)
    tau = _tau(obstacles)
    assert d_c < 1e-4 and turn * tau <= 1.0
    assert tau < 1e-4 and turn * tau > 1e-3   # short, and not absurdly so
