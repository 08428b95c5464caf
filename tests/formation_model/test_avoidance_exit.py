"""U3 and the avoidance surfaces are continuous across the exit guard.

A continuous-time solver evaluates a location's flow beyond its exit guard
(the stages of the step that crosses it, and the event location inside that
step), so the flow must be the continuous extension there (docs/design.md §2,
rule 7 of ``hybrid.automaton``). With the fading meeting point of section
3.4 (``meeting_band > 0``), the meeting point of a robot whose last
participant fades out collapses onto the robot: ``d_ci -> 0``, so ``rho_ca``
of eq. 19 grows without bound and ``omega_i`` is at its saturation
``omega_max``, while ``gamma_bar_i`` stays the bearing of that participant.
The values asserted are those closed forms, computed here from the positions.
"""

import math

import numpy as np
import pytest

from formation_model import scenario
from formation_model.model import AVOIDANCE, FOLLOWING, FormationModel


def _state(m, d, theta0=0.4):
    """Followers 0 and 1 at distance ``d`` far from everything else;
    follower 2 further away; follower 0 heading ``theta0``."""
    n = m.n
    x = m.initial_state().copy()
    base = np.array([40.0, -30.0])
    pos = [base, base + d * np.array([math.cos(0.3), math.sin(0.3)]), base + np.array([10.0, 10.0])]
    for i, p in enumerate(pos):
        x[i], x[n + i] = p
    x[2 * n:3 * n] = [theta0, 2.0, -1.0]
    return x, pos


@pytest.mark.parametrize("eps", [1e-4, 1e-7, 1e-10])
def test_u3_and_surfaces_continuous_at_the_exit(eps):
    rec = scenario.load("paper").record()
    m = FormationModel(rec, probes=True)
    lam_exit = float(m.r_exit[0])
    modes = np.array([AVOIDANCE, AVOIDANCE, FOLLOWING])
    sigma = np.array([[1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]])
    t = 0.0
    inside, pos = _state(m, lam_exit - eps)
    outside, _ = _state(m, lam_exit + eps)
    at, _ = _state(m, lam_exit)
    # the closed forms of the limit: gamma_0 = theta_0 - (bearing of follower 1 + pi), wrapped
    bearing = math.atan2(pos[1][1] - pos[0][1], pos[1][0] - pos[0][0])
    gamma0 = (0.4 - (bearing + math.pi) + math.pi) % (2 * math.pi) - math.pi
    u = {}
    for name, x in (("inside", inside), ("at", at), ("outside", outside)):
        u[name] = np.asarray(m.control(t, x, rec, modes, sigma))
        s = np.asarray(m.s_gamma(t, x, rec))
        assert s[0] == pytest.approx(math.sin(gamma0), abs=1e-6), name
        gate = np.asarray(m.s_gate_ca(t, x, rec))
        assert gate[0] == pytest.approx(math.cos(gamma0) - math.cos(rec["k"] * math.pi), abs=1e-6), name
        # omega_i = -omega_max sigma_gamma at the saturation of rho_ca (d_ci -> 0)
        assert u[name][1, 0] == pytest.approx(-rec["omega_max"] * sigma[0, 0]), name
        assert u[name][1, 1] == pytest.approx(-rec["omega_max"] * sigma[1, 0]), name
    assert np.max(np.abs(u["inside"] - u["outside"])) < 1e-9


def test_kinks_of_u3_by_hand():
    """``k_avoidance``: where the weights of the meeting point reach 0 and 1
    and where the gain reaches ``omega_max``, from the positions."""
    rec = scenario.load("paper").record()
    m = FormationModel(rec, probes=True)
    d = 0.68                                   # inside the fading band (0.65, 0.7)
    x, pos = _state(m, d)
    k = np.asarray(m.k_avoidance(0.0, x, rec))
    r, band = float(m.r_exit[0]), float(rec["meeting_band"])
    others = m.n + len(m.obstacles)            # leader, the other followers, the obstacles
    assert k.shape == (m.n, 2 * others + 1)
    # follower 0's columns: leader, follower 1, follower 2, obstacles
    assert k[0, 1] == pytest.approx(r - d, abs=1e-12)
    assert k[0, others + 1] == pytest.approx(r - band - d, abs=1e-12)
    # only follower 1 takes part, with weight w = (r - d)/band: d_c = w d / (1 + w)
    w = (r - d) / band
    d_c = w * d / (1 + w)
    den = 1.0 + rec["d_min"] if rec["variants"]["denominator"] == "corrected" else 1.0 - rec["d_min"]
    sat = rec["v_max"] * (1 + rec["d_max"]) - d_c * (rec["omega_max"] * den - rec["rho_2"])
    assert k[0, -1] == pytest.approx(sat, rel=1e-9)
