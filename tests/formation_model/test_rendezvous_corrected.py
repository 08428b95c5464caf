"""The corrected rendezvous law (``rendezvous_omega = corrected``) in the closed loop.

The derivative of ``eps_rdv^2/2`` is formed here from eq. 1 and the geometry,
independently of ``proofs``: ``eps_rdv = theta_i - alpha_i`` with ``theta_i'
= (1 + d_2i) omega_i`` and ``alpha_i' = (r_x r_y' - r_y r_x')/|r|^2`` for ``r
= p_L - p_i``, the leader moving at its true velocity and the follower's
velocity ``(1 + d_1i) v_i (cos theta_i, sin theta_i)``.
"""

import json
import math

import numpy as np
import pytest

from formation_model import scenario, simulate_scenario
from formation.cli import main
from formation_model.model import RENDEZVOUS, FormationModel
from formation_model.supervisor import build_automaton


def _model():
    sc = scenario.load("paper", overrides={"rendezvous_omega": "corrected"})
    return FormationModel(sc.record())


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def _lyapunov_rate(m, t, z, bearing, eps, eta, d1, d2):
    """``eps eps'`` and ``v_i`` for one follower per entry of the arrays (n = m.n).

    ``bearing`` is ``alpha_i``, the direction from the follower to the leader;
    the differentiator output is set so that ``v_L_hat = v_L - eta``.
    """
    n = m.n
    x_L, y_L, th_L, v_L, w_L = m.leader.state(t)
    X, Y = x_L - z * np.cos(bearing), y_L - z * np.sin(bearing)
    TH = bearing + eps
    v_hat = v_L - eta
    xi2 = np.array([np.full(n, v_hat * math.cos(th_L)), np.full(n, v_hat * math.sin(th_L)),
                    np.full(n, w_L)])
    x = np.concatenate((X, Y, TH, np.zeros(3 * n), xi2.ravel()))
    # sides of the rendezvous surfaces (gate, eps_rdv), by hand
    gate = np.sign(np.cos(eps) - math.cos(m.p["kappa"] * math.pi / 2))
    sigma = np.column_stack((gate, np.sign(np.sin(eps))))
    v, w = m.control(t, x, m.p, np.full(n, RENDEZVOUS), sigma)[:2]
    rx, ry = x_L - X, y_L - Y
    drx = v_L * math.cos(th_L) - (1 + d1) * v * np.cos(TH)
    dry = v_L * math.sin(th_L) - (1 + d1) * v * np.sin(TH)
    d_alpha = (rx * dry - ry * drx) / (rx ** 2 + ry ** 2)
    d_eps = (1 + d2) * w - d_alpha
    return eps * d_eps, v


def test_corrected_law_satisfies_lemma_2_rate_at_sampled_states():
    m = _model()
    p = m.p
    K, rho, eb, dmin, dmax = p["K_rdv"], p["rho_rdv"], p["eta_bar"], p["d_min"], p["d_max"]
    rng = np.random.default_rng(7)
    checked = gated = 0
    for t in (5.0, 17.0, 40.0):                    # leader straight, turning left, turning right
        for _ in range(12):
            z = rng.uniform(p["delta_min"], 5.0, m.n)
            bearing = rng.uniform(-math.pi, math.pi, m.n)
            eps = _wrap(rng.uniform(-math.pi, math.pi, m.n))
            for eta in (-eb, eb):
                for d1 in (dmin, dmax):
                    for d2 in (dmin, dmax):
                        rate, v = _lyapunov_rate(m, t, z, bearing, eps, eta, d1, d2)
                        bound = -K * eps ** 2 - rho * np.abs(eps)
                        # the lemma's domain: v_i >= 0 (see the next test for v_i < 0)
                        ok = v >= 0
                        assert np.all(rate[ok] <= bound[ok] + 1e-12)
                        checked += int(ok.sum())
                        gated += int((ok & (v == 0)).sum())
    # both sides of the gate of eq. 13 were visited
    assert checked > 600 and 100 < gated < checked - 100


def test_corrected_law_bound_not_guaranteed_when_eq_13_gives_negative_speed():
    # t = 5: leader at (1.5, 0) heading 0 at v_L = 0.3. Followers 0.7 m ahead of it: alpha = pi,
    # C_alpha = -1, S_alpha = 0; eps = -0.78; eta = -eta_bar so v_L_hat = 0.35.
    # eq. 13 (literal, eta_v bound): v = cos(0.78)(-0.35 + 0.05 + 0.1)/1.1 < 0
    m = _model()
    n = m.n
    eps = np.full(n, -0.78)
    rate, v = _lyapunov_rate(m, 5.0, np.full(n, 0.7), np.full(n, math.pi), eps, -0.05, -0.1, -0.1)
    v_ref = math.cos(0.78) * (-0.35 + 0.05 + 0.1) / 1.1
    assert v == pytest.approx(np.full(n, v_ref))
    # by hand with S_alpha = 0, d_1 = d_2 = d_min = -0.1, z = 0.7, sign(eps) = -1:
    # theta' = 0.9 omega = -(-rho + 1.2 v sin(eps)/z + K eps) and
    # alpha' = -0.9 v sin(eps)/z (eq. 1: the leader moves along r and does not turn it), so
    # eps' = 0.1 - 1.2 v sin(eps)/0.7 + 0.78 + 0.9 v sin(eps)/0.7
    s = math.sin(-0.78)
    rate_ref = -0.78 * (0.1 - 1.2 * v_ref * s / 0.7 + 0.78 + 0.9 * v_ref * s / 0.7)
    assert rate == pytest.approx(np.full(n, rate_ref), abs=1e-12)
    bound = -1.0 * 0.78 ** 2 - 0.1 * 0.78
    assert rate_ref > bound


def test_corrected_variant_is_accepted_simulated_and_recorded(tmp_path, capsys):
    sc = scenario.load("paper", overrides={"rendezvous_omega": "corrected", "duration": 2.0})
    m = FormationModel(sc.record())
    rdv = build_automaton(m).locations[RENDEZVOUS]
    assert rdv.surface_names == ["gate_rdv", "eps_rdv"]          # sign(eps_rdv) is a surface
    tr = simulate_scenario(sc, semantics="sampled")
    assert tr.status == "finished" and tr.params["variants"]["rendezvous_omega"] == "corrected"
    assert main(["simulate", "paper", "--semantics", "sampled", "--duration", "1",
                 "--set", "rendezvous_omega=corrected", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["variants"]["rendezvous_omega"] == "corrected"
    capsys.readouterr()
