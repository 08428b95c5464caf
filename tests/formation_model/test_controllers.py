"""U1, U2, U3 against the paper's formulas evaluated by hand at one point."""

import math

import numpy as np
import pytest

from formation_model.avoidance import avoidance_control, z2
from formation_model.following import following_control, rho_0, zeta_of
from formation_model.rendezvous import rendezvous_control, rendezvous_omega_corrected

D_MIN, D_MAX, ETA = -0.1, 0.2, 0.05


def test_zeta_ramp():
    assert zeta_of(np.array([0.5, 0.8, 0.9, 1.0, 1.3]), 0.8, 1.0).tolist() == pytest.approx(
        [0.0, 0.0, 0.5, 1.0, 1.0])


def test_rho_0_readings():
    # literal: |w|^((d_max - d_min)/(1 - d_min)) + eta = 0.2^(0.3/1.1) + 0.05
    assert rho_0(np.array(0.2), D_MIN, D_MAX, ETA, "literal") == pytest.approx(0.2 ** (0.3 / 1.1) + 0.05)
    # corrected: |w| (d_max - d_min)/(1 + d_min) + eta = 0.2 * 0.3 / 0.9 + 0.05
    assert rho_0(np.array(-0.2), D_MIN, D_MAX, ETA, "corrected") == pytest.approx(0.2 / 3 + 0.05)


@pytest.mark.parametrize("variant, den", [("literal", 1.1), ("corrected", 0.9)])
def test_following_eq_10_12(variant, den):
    eps, w_hat, v_hat, z1 = 0.4, 0.1, 0.3, 0.9
    r0 = (0.1 ** (0.3 / 1.1) if variant == "literal" else 0.1 * 0.3 / 0.9) + ETA
    kw = dict(K_f=5.0, rho_f=0.01, eta_bar=ETA, d_min=D_MIN, d_max=D_MAX, delta=np.array([0.8]),
              delta_tilde=np.array([1.0]), variant=variant)
    # off the surface eps_f = 0: sign(eps_f) = +1, v = 0
    v, w = following_control(np.array([eps]), np.array([1.0]), np.array([1.0]), np.array([z1]),
                             np.array([v_hat]), np.array([w_hat]), **kw)
    assert w[0] == pytest.approx((w_hat + (5 * eps + 0.01 + r0)) / den) and v[0] == 0.0
    # sliding on eps_f = 0 (sigma inside (-1, 1)): v = zeta sign(C_alpha)(eta + d_max v_hat)/den + v_hat
    v, w = following_control(np.array([0.0]), np.array([0.3]), np.array([-1.0]), np.array([z1]),
                             np.array([v_hat]), np.array([w_hat]), **kw)
    assert v[0] == pytest.approx(0.5 * -1 * (0.05 + 0.2 * 0.3) / den + 0.3)
    assert w[0] == pytest.approx((w_hat + 0.3 * (0.01 + r0)) / den)


@pytest.mark.parametrize("eta_variant", ["zero", "bound"])
def test_rendezvous_eq_13_14(eta_variant):
    eps, z1, C, S, v_hat = 0.3, 2.0, -0.6, 0.8, 0.25
    kw = dict(rho_rdv=0.1, K_rdv=1.0, eta_bar=ETA, d_min=D_MIN, d_max=D_MAX, omega_max=20.0,
              variant="literal", omega_variant="eq14", eta_v_variant=eta_variant)
    v, w = rendezvous_control(np.array([eps]), np.array([1.0]), np.array([1.0]), np.array([z1]),
                              np.array([C]), np.array([S]), np.array([v_hat]), **kw)
    lead = C * v_hat + (abs(C) * ETA if eta_variant == "bound" else 0.0)
    v_ref = math.cos(eps) * (lead + 0.1) / 1.1
    w_ref = (-(S * v_hat + abs(S) * ETA + math.sin(eps) * 1.2 * v_ref) / z1 - 0.1
             - (1.0 + 0.3 * abs(v_ref) / z1) * eps)
    assert v[0] == pytest.approx(v_ref) and w[0] == pytest.approx(w_ref)
    # outside |eps_rdv| <= kappa pi/2 the gate side is -1: v = 0
    v, _ = rendezvous_control(np.array([eps]), np.array([1.0]), np.array([-1.0]), np.array([z1]),
                              np.array([C]), np.array([S]), np.array([v_hat]), **kw)
    assert v[0] == 0.0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_rendezvous_eq_14_corrected(sign):
    # denominator literal: v uses 1 - d_min = 1.1, omega always 1 + d_min = 0.9
    eps, z1, C, S, v_hat = 0.4 * sign, 1.6, 0.6, -0.8, 0.3
    kw = dict(rho_rdv=0.1, K_rdv=1.0, eta_bar=ETA, d_min=D_MIN, d_max=D_MAX, omega_max=20.0,
              variant="literal", omega_variant="corrected", eta_v_variant="bound")
    v, w = rendezvous_control(np.array([eps]), np.array([sign]), np.array([1.0]), np.array([z1]),
                              np.array([C]), np.array([S]), np.array([v_hat]), **kw)
    v_ref = math.cos(eps) * (0.6 * 0.3 + 0.6 * 0.05 + 0.1) / 1.1
    # robust term (|S| eta_bar + |S| v_hat (d_max - d_min)/(1 + d_min))/z + rho_rdv
    robust = (0.8 * 0.05 + 0.8 * 0.3 * 0.3 / 0.9) / 1.6 + 0.1
    w_ref = -(-0.8 * 0.3 / 1.6 + sign * robust + 1.2 * v_ref * math.sin(eps) / 1.6 + 1.0 * eps) / 0.9
    assert v[0] == pytest.approx(v_ref) and w[0] == pytest.approx(w_ref)
    # on the surface sin(eps_rdv) = 0 (sampled side 0) the sign term vanishes
    w0 = rendezvous_omega_corrected(np.array([eps]), np.array([0.0]), np.array([z1]), np.array([S]),
                                    np.array([v_hat]), np.array([v_ref]), rho_rdv=0.1, K_rdv=1.0,
                                    eta_bar=ETA, d_min=D_MIN, d_max=D_MAX)
    assert w0[0] == pytest.approx(-(-0.8 * 0.3 / 1.6 + 1.2 * v_ref * math.sin(eps) / 1.6 + eps) / 0.9)


def test_rendezvous_eq_16_and_its_saturation():
    eps, z1, C, S, v_hat = -0.2, 1.5, 0.9, 0.1, 0.3
    kw = dict(rho_rdv=0.1, K_rdv=1.0, eta_bar=ETA, d_min=D_MIN, d_max=D_MAX, omega_max=20.0,
              variant="corrected", omega_variant="eq16", eta_v_variant="zero")
    v, w = rendezvous_control(np.array([eps]), np.array([0.0]), np.array([1.0]), np.array([z1]),
                              np.array([C]), np.array([S]), np.array([v_hat]), **kw)
    v_ref = math.cos(eps) * (C * v_hat + 0.1) / 0.9
    w_ref = -(S * v_hat + abs(S) * ETA + math.sin(eps) * 1.2 * v_ref) / z1 - (1.0 + z1 / (0.3 * v_ref)) * eps
    assert v[0] == pytest.approx(v_ref) and w[0] == pytest.approx(w_ref)
    # v = 0: the printed gain is infinite; the reading saturates at omega_max with the sign of -eps
    _, w = rendezvous_control(np.array([eps]), np.array([0.0]), np.array([-1.0]), np.array([z1]),
                              np.array([C]), np.array([S]), np.array([v_hat]), **kw)
    assert w[0] == 20.0


def test_avoidance_eq_19_and_z2():
    d_c = np.array([0.4, 1e-9])
    v, w = avoidance_control(np.array([1.0, -1.0]), np.array([1.0, -1.0]), d_c, v_max=2.0, rho_2=0.1,
                             d_min=D_MIN, d_max=D_MAX, omega_max=20.0, variant="literal")
    assert v.tolist() == [2.0, 0.0]
    assert w[0] == pytest.approx(-(2.0 * 1.2 / 0.4 + 0.1) / 1.1)
    assert w[1] == 20.0  # rho_ca unbounded as d_c -> 0: saturated
    assert z2(np.array([0.2, 0.7, 3.0]), 0.7).tolist() == pytest.approx([1.7 / 1.2 - 1, 0.0, 0.0])
