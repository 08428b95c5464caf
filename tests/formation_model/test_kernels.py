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


_READINGS = [dict(denominator=den, rendezvous_omega=om, eta_v=eta)
             for den in ("literal", "corrected") for om in ("eq14", "corrected", "eq16") for eta in ("zero", "bound")]


def _control_both_paths(monkeypatch, model, t, x, modes, sigma):
    from formation_model import model as model_module
    got = model.control(t, x, model.p, modes, sigma)
    with monkeypatch.context() as m:
        m.setattr(model_module, "laws_kernel", None)
        want = model.control(t, x, model.p, modes, sigma)
    return got, want


@pytest.mark.skipif(kernels.laws_kernel is None, reason="numba not installed or FORMATION_NUMBA=0")
@pytest.mark.parametrize("reading", _READINGS, ids=lambda r: "-".join(r.values()))
def test_compiled_laws_equal_numpy_bit_for_bit(monkeypatch, reading):
    """U1 and U2 from the compiled kernel are the numpy laws' values, bit for
    bit, for every reading, at random states, modes and sides (0 included)."""
    from formation_model import scenario
    from formation_model.model import FormationModel
    sc = scenario.load("paper", overrides=dict(reading, d_min=-0.15, d_max=0.2))
    model = FormationModel(sc.record())
    n = model.n
    rng = np.random.default_rng(sorted(_READINGS, key=str).index(reading))
    for trial in range(40):
        t = float(rng.uniform(0, 60))
        x = model.initial_state() + rng.normal(scale=2.0, size=9 * n)
        # the leader's estimated velocity exactly 0 (v_hat = 0, omega_hat = 0)
        if trial % 5 == 0:
            x[6 * n:] = 0.0
        modes = rng.integers(0, 3, n)
        sigma = rng.choice([-1.0, 0.0, 1.0], size=(n, 2))
        got, want = _control_both_paths(monkeypatch, model, t, x, modes, sigma)
        assert got.shape == want.shape == (4, n)
        assert got.tobytes() == want.tobytes(), (trial, got, want)


@pytest.mark.skipif(kernels.laws_kernel is None, reason="numba not installed or FORMATION_NUMBA=0")
def test_compiled_laws_batch_with_per_run_readings(monkeypatch):
    """A batch whose runs have different parameters and readings: each run's
    U1/U2 equal the numpy path's, and a run's values equal it alone."""
    from formation_model import scenario
    from formation_model.model import FormationModel
    readings = [r for r in _READINGS if r["rendezvous_omega"] != "eq16"]
    recs = [scenario.load("paper", overrides=dict(r, seed=k, K_f=1.0 + 0.1 * k)).record()
            for k, r in enumerate(readings)]
    batch = FormationModel(recs)
    n, B = batch.n, batch.B
    rng = np.random.default_rng(7)
    X = batch.initial_state() + rng.normal(scale=1.5, size=(B, 9 * n))
    modes = rng.integers(0, 3, (B, n))
    sigma = rng.choice([-1.0, 0.0, 1.0], size=(B, n, 2))
    got, want = _control_both_paths(monkeypatch, batch, 3.0, X, modes, sigma)
    assert got.tobytes() == want.tobytes()
    for b in (0, B - 1):
        alone = FormationModel(recs[b]).control(3.0, X[b].copy(), recs[b], modes[b], sigma[b])
        assert alone.tobytes() == got[b].tobytes()


def test_laws_by_hand():
    """U1 of eq. 10/12 and U2 of eq. 13/14 at one follower, from the paper's
    formulas written out here (literal denominator, eta_v = bound)."""
    from formation_model import scenario
    from formation_model.model import FormationModel
    rec = scenario.load("paper").record()
    model = FormationModel(rec)
    n = model.n
    x = model.initial_state()
    x[6 * n:9 * n] = np.repeat([0.3, -0.4, 0.2], n)          # xi_2: v_hat = 0.5, omega_hat = 0.2
    x_L, y_L, th_L = model.leader.state(0.0)[:3]
    modes = np.array([0, 1] + [0] * (n - 2))
    sigma = np.array([[1.0, -1.0], [1.0, -1.0]] + [[0.0, 0.0]] * (n - 2))
    u = model.control(0.0, x, rec, modes, sigma)
    den = 1.0 - rec["d_min"]
    for i in (0, 1):
        dx, dy = x_L - x[i], y_L - x[n + i]
        z1, alpha = np.hypot(dx, dy), np.arctan2(dy, dx)
        th = x[2 * n + i]
        if i == 0:
            eps = np.angle(np.exp(1j * (th_L - th)))
            rho0 = 0.2 ** ((rec["d_max"] - rec["d_min"]) / (1 - rec["d_min"])) + rec["eta_bar"]
            w = (0.2 + (rec["K_f"] * abs(eps) + rec["rho_f"] + rho0) * 1.0) / den
            assert u[1, i] == pytest.approx(w, rel=1e-12)
            assert u[0, i] == 0.0                 # |sign(eps_f)| = 1: v = 0 (eq. 12)
        else:
            eps = np.angle(np.exp(1j * (th - alpha)))
            C, S = np.cos(alpha - th_L), np.sin(alpha - th_L)
            v = np.cos(eps) * (C * 0.5 + abs(C) * rec["eta_bar"] + rec["rho_rdv"]) / den   # gate open
            w = (-(S * 0.5 + abs(S) * rec["eta_bar"] + np.sin(eps) * (1 + rec["d_max"]) * v) / z1
                 - rec["rho_rdv"] * -1.0 - (rec["K_rdv"] + (rec["d_max"] - rec["d_min"]) * abs(v) / z1) * eps)
            assert u[0, i] == pytest.approx(v, rel=1e-12)
            assert u[1, i] == pytest.approx(w, rel=1e-12)


@pytest.mark.skipif(kernels.rk4_kernel is None, reason="numba not installed or FORMATION_NUMBA=0")
@pytest.mark.parametrize("batched", [False, True])
def test_plant_step_is_the_engines_rk4_of_the_plant(batched):
    """``FormationModel.plant_step`` (one compiled call) gives the engine's
    RK4 of ``plant`` (four calls) bit for bit: hybrid.System(plant_step=...)."""
    from formation_model import scenario
    from formation_model.model import FormationModel
    from hybrid.engine import rk4_step
    recs = [scenario.load("paper", overrides={"seed": k, "alpha": 2.0 + k}).record() for k in range(3)]
    model = FormationModel(recs if batched else recs[0])
    n = model.n
    rng = np.random.default_rng(3)
    x = model.initial_state() + rng.normal(scale=0.5, size=model.initial_state().shape)
    u = rng.normal(size=(3, 4, n) if batched else (4, n))
    modes = np.zeros((3, n) if batched else n, dtype=np.int64)
    for t, h in ((0.0, 0.01), (17.97, 0.01), (29.995, 0.005)):
        got = model.plant_step(t, h, x, model.p, modes, u)
        want = rk4_step(lambda tt, xx: model.plant(tt, xx, model.p, modes, u), t, h, x)
        assert got.shape == x.shape
        assert got.tobytes() == want.tobytes()


@pytest.mark.skipif(kernels.meeting_weights_kernel is None, reason="numba not installed or FORMATION_NUMBA=0")
@pytest.mark.parametrize("band", [0.05, 0.0])
def test_compiled_meeting_points_equal_numpy_bit_for_bit(monkeypatch, band):
    """gamma_i and d_ci of section 3.4 (one run, dense block): the compiled
    weights and finish give the numpy path's bits, participants or none."""
    from formation_model import model as model_module
    from formation_model.geometry import Neighbours
    rng = np.random.default_rng(int(band * 100))
    n, n_o = 4, 2
    nb = Neighbours(rng.normal(scale=1.0, size=(n_o, 2)), n + 1)
    hits = 0
    for trial in range(200):
        P = rng.normal(scale=1.0 if trial % 4 else 5.0, size=(1, n + 1, 2))
        theta = rng.uniform(-4, 4, (1, n))
        radius = rng.uniform(0.3, 1.2, (1, n))
        sq, clear = nb.dense_block(P)
        got = model_module.avoidance_geometry(nb, P, theta, radius, band, clear, sq)
        with monkeypatch.context() as m:
            m.setattr(model_module, "meeting_weights_kernel", None)
            want = model_module.avoidance_geometry(nb, P, theta, radius, band, clear, sq)
        hits += int(np.isfinite(want[1]).sum())
        assert got[0].tobytes() == want[0].tobytes() and got[1].tobytes() == want[1].tobytes()
    assert hits > 50                     # the comparison saw many participants


@pytest.mark.skipif(kernels.bearing_kernel is None, reason="numba not installed or FORMATION_NUMBA=0")
def test_compiled_positions_and_bearing_equal_numpy(monkeypatch):
    """Positions (leader first) and z_1i, alpha_i of eq. 2: compiled and
    numpy paths give the same bits, for one run and a batch with two leader paths."""
    from formation_model import model as model_module
    from formation_model import scenario
    recs = [scenario.load("paper", overrides={"seed": k}).record() for k in range(3)]
    recs[2]["leader"] = {"start": [1.0, -2.0, 0.3], "segments": [[60.0, 0.2, 0.05]]}
    rng = np.random.default_rng(11)
    for model in (model_module.FormationModel(recs[0]), model_module.FormationModel(recs)):
        x = model.initial_state() + rng.normal(scale=2.0, size=model.initial_state().shape)
        for t in (0.0, 12.345, 59.99):
            got_P, got_b = model.positions(t, x), model._bearing(t, x)
            with monkeypatch.context() as m:
                m.setattr(model_module, "positions_kernel", None)
                m.setattr(model_module, "bearing_kernel", None)
                want_P, want_b = model.positions(t, x), model._bearing(t, x)
            assert got_P.tobytes() == want_P.tobytes()
            for g, w in zip(got_b, want_b):
                assert np.asarray(g).tobytes() == np.asarray(w).tobytes()


@pytest.mark.skipif(kernels.surfaces_kernel is None, reason="numba not installed or FORMATION_NUMBA=0")
@pytest.mark.parametrize("omega", ["eq14", "eq16"])
def test_all_surfaces_equal_the_surface_functions(omega):
    """``FormationModel.all_surfaces`` (one compiled call) gives each
    location's own surface functions bit for bit, one run and a batch."""
    from formation_model import scenario
    from formation_model.model import FormationModel
    from formation_model.supervisor import build_automaton
    recs = [scenario.load("paper", overrides={"seed": k, "rendezvous_omega": omega, "kappa": 0.3 + 0.1 * k}).record()
            for k in range(3)]
    rng = np.random.default_rng(5)
    for model in (FormationModel(recs[0]), FormationModel(recs)):
        locations = build_automaton(model).locations
        n = model.n
        for _ in range(20):
            x = model.initial_state() + rng.normal(scale=1.0, size=model.initial_state().shape)
            modes = rng.integers(0, 3, (model.B, n) if model.batched else n)
            t = float(rng.uniform(0, 60))
            got = model.all_surfaces(t, x, model.p, modes)
            M = modes.reshape(-1, n)
            G = got.reshape(-1, n, 2)
            for b in range(len(M)):
                for i in range(n):
                    for j, s in enumerate(locations[M[b, i]].surfaces):
                        want = np.asarray(s(t, x, model.p)).reshape(-1, n)[b, i]
                        assert G[b, i, j].tobytes() == want.tobytes(), (b, i, j)
