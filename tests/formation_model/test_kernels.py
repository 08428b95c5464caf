"""The compiled plant (optional numba) gives the numpy path's bits."""

import numpy as np
import pytest

from formation_model import kernels
from formation_model.differentiator import differentiator_rhs
from formation_model.robots import unicycle_rhs


def _numpy_plant(X, U, d, f, alpha, beta, n):
    dX, dY, dTH = unicycle_rhs(X[:, 2 * n:3 * n], U[:, 0], U[:, 1], d[:, 0], d[:, 1])
    dxi1, dxi2 = differentiator_rhs(X[:, 3 * n:6 * n], X[:, 6 * n:], f, alpha[:, None], beta[:, None])
    return np.concatenate((dX, dY, dTH, dxi1, dxi2), axis=1)


@pytest.mark.skipif(kernels.plant_kernel is None, reason="numba not installed or FORMATION_NUMBA=0")
@pytest.mark.parametrize("B, n, shared_f", [(1, 3, True), (7, 3, False), (5, 30, True)])
def test_compiled_plant_equals_numpy_bit_for_bit(B, n, shared_f):
    rng = np.random.default_rng(B * n)
    X = rng.normal(scale=3.0, size=(B, 9 * n))
    f = rng.normal(scale=3.0, size=(1 if shared_f else B, 3 * n))
    # e = xi_1 - f exactly 0 (sign 0), and -0.0 in the state
    X[:, 3 * n] = f[:, 0]
    X[0, 6 * n] = -0.0
    U, d = rng.normal(size=(B, 2, n)), rng.uniform(-0.1, 0.2, size=(B, 2, n))
    alpha, beta = rng.uniform(1, 3, B), rng.uniform(0.5, 2, B)
    got = kernels.plant_kernel(X, U, d, f, alpha, beta, n)
    want = _numpy_plant(X, U, d, f, alpha, beta, n)
    assert got.tobytes() == want.tobytes()
    # by hand, one entry of each block: eq. 1 and section 3.1
    b, i = B - 1, n - 1
    th, v, w = X[b, 2 * n + i], U[b, 0, i], U[b, 1, i]
    assert got[b, i] == pytest.approx(np.cos(th) * (1 + d[b, 0, i]) * v, rel=1e-15)
    assert got[b, 2 * n + i] == pytest.approx((1 + d[b, 1, i]) * w, rel=1e-15)
    e = X[b, 6 * n - 1] - f[-1, -1]
    assert got[b, 6 * n - 1] == pytest.approx(-alpha[b] * np.sign(e) * abs(e) ** 0.75 + X[b, -1], rel=1e-12)
    assert got[b, -1] == pytest.approx(-beta[b] * np.sign(e) * abs(e) ** 0.5, rel=1e-12)


@pytest.mark.skipif(kernels.distance_kernel is None, reason="numba not installed or FORMATION_NUMBA=0")
@pytest.mark.parametrize("B, n, n_o, shared", [(1, 3, 2, True), (6, 4, 3, False), (3, 5, 0, True)])
def test_compiled_distance_block_equals_numpy_bit_for_bit(B, n, n_o, shared):
    from formation_model.geometry import Neighbours
    rng = np.random.default_rng(B + n + n_o)
    P = rng.normal(scale=2.0, size=(B, n + 1, 2))
    P[0, 2] = P[0, 1]                      # two robots on one spot: clearance 0
    obst = rng.normal(scale=2.0, size=(1 if shared else B, n_o, 2))
    nb = Neighbours(obst[0] if shared else obst, n + 1)
    sq, clear = kernels.distance_kernel(P, nb._obst)
    want_sq = nb.sq_distances(P)
    assert sq.tobytes() == want_sq.tobytes()
    assert clear.tobytes() == nb.clearance(P, want_sq).tobytes()
    assert clear[0, 0] == 0.0 and clear[0, 1] == 0.0
    # by hand: follower 0 of the last run against every other point of its run
    others = np.concatenate((np.delete(P[-1], 1, axis=0), obst[-1 if not shared else 0]))
    assert clear[-1, 0] == pytest.approx(np.min(np.hypot(*(others - P[-1, 1]).T)), rel=1e-15)
