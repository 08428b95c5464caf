"""Lemma checks decided over the reachable set, not over filtered box vertices (issue 11)."""
import itertools

import numpy as np
import pytest
import sympy as sp

import proofs
from proofs import decide as _decide
from proofs import lemmas



def _paper_params(**change):
    """The paper scenario's parameters (formation_model/paper.py), written out."""
    p = {"n_followers": 3, "n_obstacles": 2, "d_min": -0.1, "d_max": 0.2, "v_L_max": 0.5,
         "omega_L_max": 0.2, "v_max": 2.0, "omega_max": 20.0, "K_f": 5.0, "rho_f": 0.01,
         "rho_1": 2.0, "rho_rdv": 0.1, "K_rdv": 1.0, "kappa": 0.5, "rho_2": 0.1, "k": 0.25,
         "delta": [0.8, 1.0, 1.2], "delta_tilde": [1.0, 1.2, 1.4], "lambda": [0.5] * 3,
         "Lambda": [0.7] * 3, "delta_min": 0.7, "delta_max": 1.3, "eta_bar": 0.05}
    p.update(change)
    return p


def test_lemma1_W_f_fails_at_the_reachable_point_of_the_issue():
    # check paper --set denominator=corrected --set d_min=-0.3 --set d_max=0.2:
    # C_alpha = 1, d_1 = -0.3, v_hat = 0.45, eta_v = 0.05 (v_L = 0.5 = v_L_max, reachable):
    # v_i = (eta_bar + d_max v_hat)/(1 + d_min) + v_hat = 0.14/0.7 + 0.45 = 0.65 and
    # dW_f/dt / z = -(1 + d_1) v_i C + (v_hat + eta) C = -0.7 * 0.65 + 0.5 = +0.045
    res = proofs.check(_paper_params(d_min=-0.3), {"denominator": "corrected"}, feasibility=False)
    wf = {x.id: x for x in res.lemmas}["lemma1_W_f"]
    assert not wf.holds and wf.proven
    assert wf.violation == pytest.approx(-0.7 * 0.65 + 0.5, abs=1e-12)
    cx = wf.counterexample
    assert cx["reachable"] and cx["v_L_hat"] + cx["eta_v"] == pytest.approx(0.5)
    assert (cx["C_alpha"], cx["d_1i"]) == (1.0, -0.3)
    assert "superset box only" not in wf.argument
    # the box vertex v_hat = v_L_max + eta_bar = 0.55, eta = 0.05 (v_L = 0.6, unreachable)
    # gives 0.055 by the same formula; it must not be what is reported
    assert wf.violation < 0.055 - 1e-6


def test_reachable_polytope_by_brute_force():
    # max of dW_f/dt / z over a fine grid of the reachable (v_hat, eta) set, by hand
    p = _paper_params(d_min=-0.3)
    D, eb, vL = 0.7, 0.05, 0.5
    worst = -np.inf
    for C, d1 in itertools.product((-1.0, 0.0, 1.0), (-0.3, 0.2)):
        v_hat, eta = np.meshgrid(np.linspace(0, vL + eb, 221), np.linspace(-eb, eb, 201))
        ok = (v_hat + eta >= -1e-12) & (v_hat + eta <= vL + 1e-12)
        v_i = np.sign(C) * (eb + p["d_max"] * v_hat) / D + v_hat
        dw = -(1 + d1) * v_i * C + (v_hat + eta) * C
        worst = max(worst, dw[ok].max())
    res = lemmas.check_lemma("lemma1_W_f", proofs.params.validate(p),
                             proofs.params.validate_variants({"denominator": "corrected"}), (2, 3))
    assert res.violation == pytest.approx(worst, abs=1e-12)


def test_polytope_detection_falls_back_where_not_exact():
    V = proofs.params.validate_variants({"denominator": "literal"})
    # literal rho_0 = |w|^a: w is not affine, so V_f keeps the superset box
    assert lemmas.problem("lemma1_V_f", V).polytope == ()
    # V_rdv's reachability uses Max(...): not linear, superset box
    assert lemmas.problem("lemma2_V_rdv", V).polytope == ()
    assert set(map(str, lemmas.problem("lemma1_W_f", V).polytope)) == {"eta", "v_hat"}


def test_decide_on_a_hand_polytope():
    # minimise x + y over the box [0, 1]^2 cut by 0.5 <= x + 2 y <= 1 (hand: the vertices are
    # (0.5, 0), (1, 0), (0, 0.25), (0, 0.5); min x + y = 0.25 at (0, 0.25))
    x, y = sp.symbols("x y", real=True)
    prob = _decide.Problem(x + y - 0.3, (), ((x, 0, 1), (y, 0, 1)), (), reach=(x + 2 * y, 0.5, 1))
    dec = _decide.decide(prob, {})
    assert dec.minimum == pytest.approx(0.25 - 0.3) and not dec.holds and dec.reachable
    assert dec.point == pytest.approx({"x": 0.0, "y": 0.25})
    # empty reachable set: nothing to violate
    empty = _decide.Problem(x + y - 0.3, (), ((x, 0, 1), (y, 0, 1)), (), reach=(x + 2 * y, 5, 6))
    assert _decide.decide(empty, {}).holds

