"""U3's declared time scale bounds the meeting point's speed while a
participant fades in or out (contract rule 8, ``avoidance.time_scale``).

The meeting point of section 3.4, written out here from its definition
(the mean of the follower and its participants, each weighted by
``clip((r_exit - d_ij) / meeting_band, 0, 1)``): ``c - p_i = sum_j w_j (p_j
- p_i) / (1 + sum_j w_j)``. A follower moving at the speed bound ``v_max (1
+ d_max)`` among static obstacles, one inside the participation radius and
one in its fading band, moves that offset at the rate its central
difference gives; the declared scale must satisfy ``|d(c - p_i)/dt| <=
d_ci / tau_i`` in every direction of motion (the bearing of the meeting
point then turns by at most one radian over a scale). Without the fading
term, ``d_ci / (2 v_max (1 + d_max))`` is short of that rate by about
``2 r_exit / meeting_band``: in run 11 of the continuous evidence the
meeting point moved 0.09 m in 3.3 ms across such a band and one solver step
of 6 ms left the trace 2835 tolerances off the solution.
"""

import numpy as np
import pytest

from formation_model import FormationModel, scenario

FOLLOWER = (-5.0, 0.0, 0.3)          # the leader starts 5 m away, beyond r_exit
V_MAX, D_MAX, R_EXIT, BAND = 2.0, 0.2, 0.7, 0.05


def _model(obstacles):
    sc = scenario.from_dict({"base": "paper", "robots": [list(FOLLOWER)], "obstacles": obstacles,
                             "params": {"delta": [1.0], "delta_tilde": [1.2], "lambda": [0.5], "Lambda": [R_EXIT],
                                        "meeting_band": BAND, "v_max": V_MAX, "d_max": D_MAX}})
    return FormationModel(sc.record())


def _offset(p, obstacles):
    """``c - p_i`` of the follower at ``p`` (section 3.4, the definition)."""
    u = np.asarray(obstacles, dtype=float) - p
    w = np.clip((R_EXIT - np.hypot(u[:, 0], u[:, 1])) / BAND, 0.0, 1.0)
    return (w[:, None] * u).sum(axis=0) / (1.0 + w.sum())


@pytest.mark.parametrize("in_band", [0.66, 0.675, 0.69])
def test_the_scale_bounds_the_meeting_point_speed_in_the_band(in_band):
    obstacles = [[FOLLOWER[0] + 0.5, 0.0], [FOLLOWER[0] + in_band * np.cos(2.0), in_band * np.sin(2.0)]]
    model = _model(obstacles)
    x = model.initial_state()
    tau = model.t_avoidance(0.0, x, None)[0]
    p = np.array(FOLLOWER[:2])
    d_c = np.hypot(*_offset(p, obstacles))
    speed, h = V_MAX * (1 + D_MAX), 1e-7
    rates = [np.hypot(*(_offset(p + h * speed * e, obstacles) - _offset(p - h * speed * e, obstacles))) / (2 * h)
             for e in (np.array([np.cos(a), np.sin(a)]) for a in np.linspace(0, 2 * np.pi, 73))]
    assert max(rates) * tau / d_c <= 1.0
    # the fading term is what bounds it: the scale without it is too long here
    assert max(rates) * (d_c / (2 * speed)) / d_c > 1.0
