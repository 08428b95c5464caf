"""Lemma inequalities: proofs and counterexamples, re-checked by hand.

Counterexamples are re-evaluated with independent numpy code written here
from eq. 1, 9, 10, 13, 14, 19 (not with the library's expressions).
"""
import math

import numpy as np
import pytest

from proofs import lemmas
from proofs.conditions import participants
from proofs.params import validate, validate_variants

from proofs_cases import admissible, section4


def run(p, lemma_id, variants):
    vp = validate(p)
    V = validate_variants(variants)
    return lemmas.check_lemma(lemma_id, vp, V, tuple(participants(vp["n_followers"],
                                                                  vp["n_obstacles"])))


def vf_margin(p, eps, omega_hat, eta, d2, denominator):
    """-K eps^2 - rho_f|eps| - dV_f/dt with eq. 9 and eq. 10, by hand."""
    dmin, dmax = p["d_min"], p["d_max"]
    if denominator == "literal":
        D, rho0 = 1 - dmin, abs(omega_hat) ** ((dmax - dmin) / (1 - dmin)) + p["eta_bar"]
    else:
        D, rho0 = 1 + dmin, abs(omega_hat) * (dmax - dmin) / (1 + dmin) + p["eta_bar"]
    omega = (omega_hat + (p["K_f"] * abs(eps) + p["rho_f"] + rho0) * np.sign(eps)) / D
    dV = eps * (omega_hat + eta - omega * (1 + d2))
    return -p["K_f"] * eps ** 2 - p["rho_f"] * abs(eps) - dV


def test_lemma1_literal_fails_with_signed_d_min():
    p = section4()
    res = run(p, "lemma1_V_f", {"denominator": "literal"})
    assert not res.holds
    cx = res.counterexample
    assert cx["reachable"]
    m = vf_margin(p, cx["eps_f"], cx["omega_L_hat"], cx["eta_omega"], cx["d_2i"], "literal")
    assert m == pytest.approx(-res.violation, rel=1e-9)
    # the worst point is at least as bad as this hand-picked one
    hand = vf_margin(p, math.pi, 0.0, 0.05, -0.1, "literal")
    assert hand < 0 and res.violation >= -hand - 1e-12
    assert "vertices" in res.argument


def test_lemma1_corrected_holds_and_is_proven():
    res = run(section4(), "lemma1_V_f", {"denominator": "corrected"})
    assert res.holds and res.proven and res.counterexample is None
    assert "vertices" in res.argument and "exact minimum" in res.argument


def test_lemma1_corrected_holds_on_hand_samples():
    # independent sampling of the same claim, as a cross-check of the proof
    p = section4()
    rng = np.random.default_rng(1)
    for _ in range(2000):
        eps = rng.uniform(-math.pi, math.pi)
        m = vf_margin(p, eps, rng.uniform(-0.55, 0.55), rng.uniform(-0.05, 0.05),
                      rng.uniform(-0.1, 0.6), "corrected")
        assert m >= -1e-12


def test_lemma1_power_reading_fails_for_fast_leader_turns():
    # d_min = 0: both denominators are 1; the power |w|^0.6 falls below the
    # needed (1 - 1/r_max)(|w| - rho_f) + eta_bar/r_max when |w| is large
    p = {**section4(), "d_min": 0.0, "omega_L_max": 50.0}
    w = 50.05
    needed = (1 - 1 / 1.6) * (w - 0.01) + 0.05 / 1.6
    assert w ** 0.6 + 0.05 < needed
    res = run(p, "lemma1_V_f", {"denominator": "literal"})
    assert not res.holds
    assert res.counterexample["reachable"]
    assert run(p, "lemma1_V_f", {"denominator": "corrected"}).holds
    assert run({**p, "omega_L_max": 0.5}, "lemma1_V_f", {"denominator": "literal"}).holds


def test_lemma1_Wf_needs_d_max_above_abs_d_min():
    assert run(section4(), "lemma1_W_f", {"denominator": "corrected"}).holds
    p = {**section4(), "d_min": -0.5, "d_max": 0.1}
    res = run(p, "lemma1_W_f", {"denominator": "corrected"})
    assert not res.holds and res.proven
    cx = res.counterexample
    C, vh, eta, d = cx["C_alpha"], cx["v_L_hat"], cx["eta_v"], cx["d_1i"]
    v = np.sign(C) * (0.05 + 0.1 * vh) / 0.5 + vh             # eq. 12, zeta = 1
    assert -(C * (vh + eta) - (1 + d) * v * C) == pytest.approx(-res.violation)
    # by hand at C = 1, d_1 = d_min: -dW/z = v_hat (d_min + d_max) + eta_bar - eta,
    # negative as soon as v_hat > 0 and eta = eta_bar
    assert 0.45 * (-0.4) + 0.05 - 0.05 < 0


def vrdv_margin(p, law, eps, S, v_hat, eta, v, z, d1, d2):
    """-K eps^2 - rho|eps| - eps*deps/dt, eq. 1 with eq. 14, 16 or the corrected law, by hand."""
    dmin, dmax, eb = p["d_min"], p["d_max"], p["eta_bar"]
    head = (S * v_hat + abs(S) * eb + math.sin(eps) * (1 + dmax) * v) / z
    if law == "eq14":
        omega = -head - p["rho_rdv"] * np.sign(eps) - (p["K_rdv"] + (dmax - dmin) * abs(v) / z) * eps
    elif law == "corrected":
        robust = (abs(S) * eb + abs(S) * v_hat * (dmax - dmin) / (1 + dmin)) / z + p["rho_rdv"]
        omega = -(S * v_hat / z + np.sign(eps) * robust + (1 + dmax) * v * math.sin(eps) / z
                  + p["K_rdv"] * eps) / (1 + dmin)
    else:
        omega = -head - (p["K_rdv"] + z / ((dmax - dmin) * v)) * eps
    deps = (1 + d2) * omega + ((v_hat + eta) * S + (1 + d1) * v * math.sin(eps)) / z
    return -p["K_rdv"] * eps ** 2 - p["rho_rdv"] * abs(eps) - eps * deps


def vrdv_margin_at(p, law, cx):
    """:func:`vrdv_margin` at a reported counterexample."""
    return vrdv_margin(p, law, cx["eps_rdv"], cx["S_alpha"], cx["v_L_hat"], cx["eta_v"],
                       cx["v_i"], cx["z_1i"], cx["d_1i"], cx["d_2i"])


def test_lemma2_eq14_fails_even_without_disturbance():
    # |S_alpha| eta_bar lacks sign(eps): for eps < 0 it pushes the wrong way
    p = {**section4(), "d_min": 0.0, "d_max": 0.0, "rho_rdv": 3.5}
    res = run(p, "lemma2_V_rdv", {"rendezvous_omega": "eq14", "denominator": "corrected"})
    assert not res.holds
    cx = res.counterexample
    m = vrdv_margin_at(p, "eq14", cx)
    assert m == pytest.approx(-res.violation, rel=1e-6)
    # by hand: eps = -pi, S = 1, eta = -eta_bar gives margin -2 pi eta_bar / z
    assert vrdv_margin(p, "eq14", -math.pi, 1.0, 0.3, -0.05, 0.2, 1.0, 0, 0) == pytest.approx(
        -2 * math.pi * 0.05)


def test_lemma2_eq16_fails_near_zero_error():
    p = {**section4(), "rho_rdv": 3.5}
    res = run(p, "lemma2_V_rdv", {"rendezvous_omega": "eq16", "denominator": "corrected"})
    assert not res.holds
    cx = res.counterexample
    m = vrdv_margin_at(p, "eq16", cx)
    assert m == pytest.approx(-res.violation, rel=1e-6)


def test_lemma2_corrected_law_holds():
    p = {**section4(), "rho_rdv": 3.5}
    res = run(p, "lemma2_V_rdv", {"rendezvous_omega": "corrected"})
    assert res.holds and not res.proven          # e is searched: evidence, said so
    assert "evidence, not a proof" in res.argument


def test_lemma2_corrected_law_fails_when_eq13_reverses():
    # with section 4's rho_rdv = 0.1 < v_L_max, eq. 13 gives v_i < 0 for a leader
    # moving away (C_alpha v_L_hat < -rho_rdv): v_i reaches (0.1 - 0.5 - 0.05 - 0.05)/1.1
    p = section4()
    res = run(p, "lemma2_V_rdv", {"rendezvous_omega": "corrected", "eta_v": "bound"})
    assert not res.holds
    cx = res.counterexample
    assert cx["v_i"] < 0 and abs(cx["eps_rdv"]) <= 0.5 * math.pi / 2 + 1e-12
    assert cx["v_i"] >= (0.1 - 0.5 - 0.05 - 0.05) / 1.1 - 1e-12
    m = vrdv_margin_at(p, "corrected", cx)
    assert m == pytest.approx(-res.violation, rel=1e-6)


def test_lemma2_distance_fails_although_eq13_holds():
    # rho_rdv = 3.3 > (0.5 + 0.1)/cos^2(pi/4) + 2 = 3.2, yet at C = 1,
    # |eps| = kappa pi/2, d_1 = d_min, v_hat = 0.55, eta = -0.05:
    # -rho_1 - (v_hat + eta) + cos^2 (v_hat + rho_rdv) = -2.5 + 0.5*3.85 < 0
    p = {**section4(), "rho_rdv": 3.3}
    assert 3.3 > 0.6 / math.cos(math.pi / 4) ** 2 + 2
    res = run(p, "lemma2_W_rdv", {"denominator": "corrected"})
    assert not res.holds and res.counterexample["reachable"]
    assert res.violation >= 2.5 - 0.5 * 3.85 - 1e-9


def test_lemma2_distance_holds_with_room():
    assert run(admissible(), "lemma2_W_rdv", {"denominator": "corrected"}).holds


def vca_margin(p, cx, denominator):
    """-rho_2|gamma| - dV_ca/dt at a reported counterexample, eq. 1 with eq. 19, by hand."""
    gamma, d2, d_c, gbar_dot = cx["gamma_i"], cx["d_2i"], cx["d_ci"], cx["gamma_bar_dot"]
    D = 1 - p["d_min"] if denominator == "literal" else 1 + p["d_min"]
    rho_ca = p["v_max"] * (1 + p["d_max"]) / d_c
    omega = -(rho_ca + p["rho_2"]) * np.sign(gamma) / D
    return -p["rho_2"] * abs(gamma) - gamma * ((1 + d2) * omega - gbar_dot)


def test_lemma3_literal_fails_corrected_holds():
    p = section4()
    lit = run(p, "lemma3_V_ca", {"denominator": "literal"})
    assert not lit.holds
    cx = lit.counterexample
    m = vca_margin(p, cx, "literal")
    assert m == pytest.approx(-lit.violation, rel=1e-9)
    cor = run(p, "lemma3_V_ca", {"denominator": "corrected"})
    assert cor.holds and cor.proven


def test_lemma3_moving_point_fails_from_three_participants():
    p3 = section4()
    res = run(p3, "lemma3_V_ca_moving_c", {"denominator": "corrected"})
    assert not res.holds
    cx = res.counterexample
    m = vca_margin(p3, cx, "corrected")
    assert m == pytest.approx(-res.violation, rel=1e-9)
    # M = 2 (one follower, no obstacle): 2(M-1)/M = 1, the paper's accounting
    assert run(admissible(), "lemma3_V_ca_moving_c", {"denominator": "corrected"}).holds


def test_dWca_estimate_under_hypothesis():
    p = section4()
    assert run(p, "dW_ca_estimate", {"denominator": "corrected"}).holds
    lit = run(p, "dW_ca_estimate", {"denominator": "literal"})
    assert not lit.holds          # {1 - d_min} overstates the decrease when d_min < 0
    assert run({**p, "d_min": 0.0, "k": 0.3}, "dW_ca_estimate", {"denominator": "literal"}).holds
    # with k > 1/2, cos(k pi) < 0 and the worst own factor is 1 + d_max, not
    # 1 - d_min: by hand the gap is (M-1)/M v_max |cos(k pi)| d_max, M = 6
    lit0 = run({**p, "d_min": 0.0}, "dW_ca_estimate", {"denominator": "literal"})
    assert lit0.violation == pytest.approx(5 / 6 * 2 * abs(math.cos(0.9 * math.pi)) * 0.6)


def test_dWca_estimate_unconditional_fails_by_one_term():
    # without the hypothesis one more participant term (1/M) v_max (1 + d_max)
    # is uncovered; the worst M is 2
    p = section4()
    res = run(p, "dW_ca_estimate_unconditional", {"denominator": "corrected"})
    assert not res.holds
    assert res.violation == pytest.approx(2.0 * 1.6 / 2, rel=1e-9)
    assert res.counterexample["M"] == 2


def test_problem_affinity_detected():
    V = validate_variants({"denominator": "corrected"})
    prob = lemmas.problem("lemma1_V_f", V)
    assert {str(s) for s in prob.affine} == {"d_2", "eta", "w"}
    assert [str(s) for s in prob.searched] == ["e"]
    V = validate_variants({"denominator": "literal"})
    assert {str(s) for s in lemmas.problem("lemma1_V_f", V).searched} == {"w", "e"}
