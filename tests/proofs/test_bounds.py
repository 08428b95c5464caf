"""Derived quantities against the paper's formulas evaluated by hand."""
import math

import numpy as np
import pytest
import sympy as sp

from proofs import bounds, envelopes
from proofs.formula import Formula


@pytest.mark.parametrize("K_f, rho_f", [(5.0, 0.01), (1.0, 0.1), (0.3, 2.0)])
def test_T_f_bar_hand(K_f, rho_f):
    assert bounds.T_f_bar(K_f, rho_f) == pytest.approx(math.log(1 + K_f * math.pi / rho_f) / K_f)


def test_T_f_bar_section4():
    assert bounds.T_f_bar(5, 0.01) == pytest.approx(math.log(1 + 500 * math.pi) / 5, rel=1e-14)


def test_T_eps0_f_is_sup_at_pi_and_hand_value():
    T_f_bar = math.log(1 + 500 * math.pi) / 5
    assert bounds.T_eps0_f(math.pi, 5, 0.01) == pytest.approx(T_f_bar)
    assert bounds.T_eps0_f(-1.0, 5, 0.01) == pytest.approx(-math.log(0.01 / (5 + 0.01)) / 5)
    eps = np.linspace(-math.pi, math.pi, 41)
    assert np.all(bounds.T_eps0_f(eps, 5, 0.01) <= T_f_bar + 1e-12)


def test_T_rdv_hand():
    assert bounds.T_rdv_bar(1.0, 0.1) == pytest.approx(math.log(1 + 10 * math.pi))
    assert bounds.T_eps0_rdv(math.pi / 2, 2.0, 0.5) == pytest.approx(
        -math.log(0.5 / (math.pi + 0.5)) / 2)
    assert bounds.t_rdv_bar(3.0, 0.8, 2.0) == pytest.approx(1.1)
    assert bounds.T_rdv(3.0, 0.8, 2.0, 1.0, 0.1) == pytest.approx(1.1 + math.log(1 + 10 * math.pi))
    worst = 5.0 + 0.5 * math.log(1 + 10 * math.pi)
    assert bounds.T_rdv_worst(5.0, 0.8, 2.0, 1.0, 0.1, 0.5) == pytest.approx(
        (worst - 0.8) / 2 + math.log(1 + 10 * math.pi))


def test_t_ca_hand():
    assert bounds.t_ca(0.9, 0.1) == pytest.approx(0.1 * math.pi / 0.1)
    assert bounds.t_ca_gamma0(math.pi, 0.9, 0.1) == pytest.approx(0.1 * math.pi / 0.1)
    assert bounds.t_ca_gamma0(0.5 * math.pi, 0.9, 0.1) == 0.0
    assert bounds.t_ca_gamma0(-0.95 * math.pi, 0.9, 0.1) == pytest.approx(0.05 * math.pi / 0.1)


def test_Delta_and_Upsilon_hand():
    T = math.log(1 + 500 * math.pi) / 5
    assert bounds.Delta([0.8, 1.0], 0.5, 5, 0.01) == pytest.approx([0.8 + 0.5 * T, 1.0 + 0.5 * T])
    t_ca = (1 - 0.9) * math.pi / 0.1
    assert bounds.Upsilon(1.5, 7.0, 0.9, 0.1, 2.0) == pytest.approx(2.5 / (8.0 - 2 * t_ca) - 1)


def test_rho_0_readings_hand():
    w, dmin, dmax, eta = 2.0, -0.1, 0.6, 0.05
    assert bounds.rho_0_literal(w, dmin, dmax, eta) == pytest.approx(w ** (0.7 / 1.1) + eta)
    assert bounds.rho_0_corrected(w, dmin, dmax, eta) == pytest.approx(w * 0.7 / 0.9 + eta)
    assert bounds.rho_0("literal") is bounds.rho_0_literal


def test_rho_0_needed_hand_and_below_product():
    w, dmin, dmax, eta, rho_f = 3.0, -0.2, 0.4, 0.05, 0.01
    r = 1.4 / 0.8
    assert bounds.rho_0_needed(w, dmin, dmax, eta, rho_f) == pytest.approx(
        max(eta, (1 - 1 / r) * (w - rho_f) + eta / r))
    ws = np.linspace(0, 10, 101)
    assert np.all(bounds.rho_0_corrected(ws, dmin, dmax, eta)
                  >= bounds.rho_0_needed(ws, dmin, dmax, eta, rho_f) - 1e-12)


def test_rho_ca_min_hand():
    assert bounds.rho_ca_min(2.0, 0.6, 0.4) == pytest.approx(2 * 1.6 / 0.4)


@pytest.mark.parametrize("M", [2, 3, 4, 5])
@pytest.mark.parametrize("k", [0.2, 0.45, 0.9])
def test_bracket_hand(M, k):
    dmin, dmax = -0.1, 0.6
    C = math.cos(k * math.pi)
    lit = -(M - 1) / M * C * (1 - dmin) + (M - 2) / M * (1 + dmax)
    cor = -(M - 1) / M * min(C * (1 + dmin), C * (1 + dmax)) + (M - 2) / M * (1 + dmax)
    assert bounds.bracket("literal")(M, k, dmin, dmax) == pytest.approx(lit)
    assert bounds.bracket("corrected")(M, k, dmin, dmax) == pytest.approx(cor)
    assert bounds.dW_ca_bound("corrected")(M, k, dmin, dmax, 2.0, 1.5, 0.3) == pytest.approx(
        2.0 * 2.5 / 1.3 ** 2 * cor)


def test_bracket_zero_disturbance_is_paper_threshold():
    # with d = 0 the bracket is negative iff cos(k pi) > (M-2)/(M-1)
    for M in (2, 3, 6):
        k_edge = math.acos((M - 2) / (M - 1)) / math.pi
        assert bounds.bracket("corrected")(M, k_edge - 1e-6, 0, 0) < 0
        assert bounds.bracket("corrected")(M, k_edge + 1e-6, 0, 0) > 0


FORMULAS = [getattr(bounds, n) for n in bounds.__all__ if isinstance(getattr(bounds, n), Formula)]
FORMULAS += [getattr(envelopes, n) for n in envelopes.__all__]
FORMULAS += [bounds.bracket(v) for v in ("literal", "corrected")]


@pytest.mark.parametrize("formula", FORMULAS, ids=lambda f: f.name)
def test_twin_matches_sympy(formula):
    # the sympy.physics.control pattern: numeric twin vs expression at samples
    rng = np.random.default_rng(0)
    for _ in range(5):
        vals = {a: float(rng.uniform(0.2, 3.0)) for a in formula.args}
        if "M" in vals:
            vals = {a: (float(rng.integers(2, 7)) if a.name == "M" else v) for a, v in vals.items()}
        if "d_min" in {a.name for a in vals}:
            vals = {a: (-0.1 if a.name == "d_min" else 0.6 if a.name == "d_max" else v)
                    for a, v in vals.items()}
        exact = formula.expr.subs(vals)
        numeric = formula(*(vals[a] for a in formula.args))
        if exact is sp.nan:
            assert np.isnan(numeric)
        else:
            assert float(numeric) == pytest.approx(float(sp.N(exact)), rel=1e-10, abs=1e-12)


def test_twin_vectorizes():
    t = np.linspace(0, 3, 7)
    out = envelopes.eps_f_envelope(t, 0.0, 1.0, 5.0, 0.01)
    assert out.shape == (7,)
    grid = bounds.T_f_bar(np.linspace(1, 5, 4)[:, None], np.linspace(0.01, 1, 3)[None, :])
    assert grid.shape == (4, 3)
