"""Envelopes of eq. 11, 15, 17, 20 and Conjecture 5, by hand."""
import math

import numpy as np
import pytest

from proofs import envelopes


def test_eps_f_envelope_hand():
    K, rho, e0, t0 = 5.0, 0.01, 2.0, 1.0
    T = -math.log(rho / (K * e0 + rho)) / K
    t = np.array([0.5, 1.0, 1.2, t0 + T - 1e-9, t0 + T + 1e-9, 10.0])
    out = envelopes.eps_f_envelope(t, t0, -e0, K, rho)
    assert np.isnan(out[0])
    assert out[1] == pytest.approx(e0)
    assert out[2] == pytest.approx((e0 + rho / K) * math.exp(-K * 0.2) - rho / K)
    assert out[3] == pytest.approx(0.0, abs=1e-8)      # reaches 0 at t0 + T_eps0
    assert out[4] == 0.0 and out[5] == 0.0


def test_eps_rdv_envelope_hand():
    K, rho, e0 = 1.0, 0.1, math.pi
    out = envelopes.eps_rdv_envelope(np.array([0.0, 1.0]), 0.0, e0, K, rho)
    assert out[0] == pytest.approx(math.pi)
    assert out[1] == pytest.approx((math.pi + 0.1) * math.exp(-1) - 0.1)


def test_z1_rdv_envelope_hand():
    T_rdv_bar = math.log(1 + 1.0 * math.pi / 3.0) / 1.0
    args = (0.0, 0.5, 3.0, 2.5, 0.5, 1.0, 3.0, 2.0)
    out = envelopes.z1_rdv_envelope(np.array([-1.0, 0.25, 0.5, 1.0, 1.75, 2.0]), *args)
    assert np.isnan(out[0])
    assert out[1] == pytest.approx(3.0 + 0.5 * T_rdv_bar)
    assert out[3] == pytest.approx(2.5 - 2.0 * 0.5)
    assert out[4] == pytest.approx(0.0)                 # t1 + z1_t1/rho_1
    assert out[5] == 0.0


def test_gamma_envelope_hand():
    out = envelopes.gamma_envelope(np.array([0.0, 1.0, 40.0]), 0.0, -3.0, 0.1)
    assert out == pytest.approx([3.0, 2.9, 0.0])


def test_conjecture5_bounds():
    assert envelopes.z1_bound([1.0, -2.5], 1.7) == pytest.approx([1.7, 2.5])
    assert envelopes.z2_bound([0.1, 0.9], 0.4) == pytest.approx([0.4, 0.9])
