"""The kernels and formulas (formation_model.kernels, .geometry, .following, ...), compiled and as plain Python.

Every kernel runs twice here: as numba compiled it (when numba is there) and
as the plain Python function (``.py_func``; the function itself without
numba or with FORMATION_NUMBA=0); the two must give the same bits. Both are
held to references written out in this file from the paper's equations with
numpy arrays (an implementation independent of the scalar code), bit for
bit where the operations are the same and to a few ulps where the test
writes a formula differently. The whole ``paper`` trace with numba on and
off is compared in subprocesses (test_whole_trace_numba_on_and_off).
"""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from formation_model import geometry, kernels, scenario
from formation_model.model import FormationModel, avoidance_geometry

ROOT = Path(__file__).resolve().parents[2]


def plain(fn):
    """The uncompiled function of a kernel (itself when numba is absent or off)."""
    return getattr(fn, "py_func", fn)


def both(fn, *args):
    """``fn(*args)`` compiled and plain; asserts the same bits and returns the result."""
    got, ref = fn(*args), plain(fn)(*args)
    for g, r in zip(got if isinstance(got, tuple) else (got,), ref if isinstance(ref, tuple) else (ref,)):
        assert np.asarray(g).tobytes() == np.asarray(r).tobytes()
    return got


def test_every_kernel_is_exercised_here():
    # a kernel added to KERNELS without a test here fails this list
    assert set(kernels.KERNELS) == {"plant", "rk4", "laws", "surfaces", "bearing", "positions", "meeting_finish"}
    if kernels.ENABLED:
        assert all(hasattr(k, "py_func") for k in kernels.KERNELS.values())


def _numpy_plant(X, U, d, f, alpha, beta, n):
    # eq. 1 and the differentiator of section 3.1 on arrays, as the numpy model wrote them
    th = X[:, 2 * n:3 * n]
    speed = (1.0 + d[:, 0]) * U[:, 0]
    e = X[:, 3 * n:6 * n] - f
    s, sqrt_a = np.sign(e), np.sqrt(np.abs(e))
    xi1 = -alpha[:, None] * s * sqrt_a * np.sqrt(sqrt_a) + X[:, 6 * n:]
    xi2 = -beta[:, None] * s * sqrt_a
    return np.concatenate((np.cos(th) * speed, np.sin(th) * speed, (1.0 + d[:, 1]) * U[:, 1], xi1, xi2), axis=1)


@pytest.mark.parametrize("B, n, shared_f", [(1, 3, True), (7, 3, False), (5, 30, True)])
def test_plant_equals_numpy_bit_for_bit(B, n, shared_f):
    rng = np.random.default_rng(B * n)
    X = rng.normal(scale=3.0, size=(B, 9 * n))
    f = rng.normal(scale=3.0, size=(1 if shared_f else B, 3 * n))
    # e = xi_1 - f exactly 0 (sign 0), and -0.0 in the state
    X[:, 3 * n] = f[:, 0]
    X[0, 6 * n] = -0.0
    U, d = rng.normal(size=(B, 2, n)), rng.uniform(-0.1, 0.2, size=(B, 2, n))
    alpha, beta = rng.uniform(1, 3, B), rng.uniform(0.5, 2, B)
    got = both(kernels.plant_kernel, X, U, d, f, alpha, beta, n)
    assert got.tobytes() == _numpy_plant(X, U, d, f, alpha, beta, n).tobytes()
    # by hand, one entry of each block: eq. 1 and section 3.1
    b, i = B - 1, n - 1
    th, v, w = X[b, 2 * n + i], U[b, 0, i], U[b, 1, i]
    assert got[b, i] == pytest.approx(np.cos(th) * (1 + d[b, 0, i]) * v, rel=1e-15)
    assert got[b, 2 * n + i] == pytest.approx((1 + d[b, 1, i]) * w, rel=1e-15)
    e = X[b, 6 * n - 1] - f[-1, -1]
    assert got[b, 6 * n - 1] == pytest.approx(-alpha[b] * np.sign(e) * abs(e) ** 0.75 + X[b, -1], rel=1e-12)
    assert got[b, -1] == pytest.approx(-beta[b] * np.sign(e) * abs(e) ** 0.5, rel=1e-12)


@pytest.mark.parametrize("B, n, n_o, shared", [(1, 3, 2, True), (6, 4, 3, False), (3, 5, 0, True)])
def test_distance_block_equals_numpy_bit_for_bit(B, n, n_o, shared):
    rng = np.random.default_rng(B + n + n_o)
    P = rng.normal(scale=2.0, size=(B, n + 1, 2))
    P[0, 2] = P[0, 1]                      # two robots on one spot: clearance 0
    obst = rng.normal(scale=2.0, size=(1 if shared else B, n_o, 2))
    sq, clear = both(geometry.dense_block, P, obst)
    # numpy: follower minus every robot and obstacle of its run, summed squares
    Q = np.concatenate((P, np.broadcast_to(obst, (B, n_o, 2))), axis=1)
    diff = P[:, 1:, None, :] - Q[:, None, :, :]
    want_sq = np.einsum("bijk,bijk->bij", diff, diff)
    assert sq.tobytes() == want_sq.tobytes()
    own = np.zeros(want_sq.shape[1:], dtype=bool)
    own[np.arange(n), np.arange(n) + 1] = True
    assert clear.tobytes() == np.sqrt(np.where(own, np.inf, want_sq).min(axis=-1)).tobytes()
    assert clear[0, 0] == 0.0 and clear[0, 1] == 0.0
    # by hand: follower 0 of the last run against every other point of its run
    others = np.concatenate((np.delete(P[-1], 1, axis=0), obst[-1 if not shared else 0]))
    assert clear[-1, 0] == pytest.approx(np.min(np.hypot(*(others - P[-1, 1]).T)), rel=1e-15)
    # the Neighbours methods are this block
    nb = geometry.Neighbours(obst[0] if shared else obst, n + 1)
    assert nb.sq_distances(P).tobytes() == sq.tobytes() and nb.clearance(P).tobytes() == clear.tobytes()


_READINGS = [dict(denominator=den, rendezvous_omega=om, eta_v=eta)
             for den in ("literal", "corrected") for om in ("eq14", "corrected", "eq16") for eta in ("zero", "bound")]


def _law_by_hand(rec, mode, x, n, i, pose, sigma, d_c):
    """U1 (eq. 10, 12), U2 (eq. 13 with eq. 14, 16 or the correction) and U3 (eq. 19)
    of follower ``i``, written out from the paper with the record's readings."""
    var = rec["variants"]
    d_min, d_max, eta = rec["d_min"], rec["d_max"], rec["eta_bar"]
    den = 1.0 - d_min if var["denominator"] == "literal" else 1.0 + d_min
    s0, s1 = sigma
    if mode == 2:
        gain = min((rec["v_max"] * (1 + d_max) / d_c + rec["rho_2"]) / den, rec["omega_max"])
        return rec["v_max"] * (1 + s1) / 2, -gain * s0
    x_L, y_L, th_L = pose
    dx, dy = x_L - x[i], y_L - x[n + i]
    z1, alpha = np.hypot(dx, dy), np.arctan2(dy, dx)
    th = x[2 * n + i]
    v_hat, w_hat = np.hypot(x[6 * n + i], x[7 * n + i]), x[8 * n + i]
    if mode == 0:
        eps = np.angle(np.exp(1j * (th_L - th)))
        if var["denominator"] == "literal":
            rho0 = abs(w_hat) ** ((d_max - d_min) / (1 - d_min)) + eta
        else:
            rho0 = abs(w_hat) * (d_max - d_min) / (1 + d_min) + eta
        zeta = np.clip((z1 - rec["delta"][i]) / (rec["delta_tilde"][i] - rec["delta"][i]), 0, 1)
        v = zeta * s1 * (eta + d_max * v_hat) / den + v_hat if abs(s0) < 1 else 0.0
        return v, (w_hat + (rec["K_f"] * abs(eps) + rec["rho_f"] + rho0) * s0) / den
    eps = np.angle(np.exp(1j * (th - alpha)))
    C, S = np.cos(alpha - th_L), np.sin(alpha - th_L)
    lead = C * v_hat + (abs(C) * eta if var["eta_v"] == "bound" else 0.0)
    v = (1 + s0) / 2 * np.cos(eps) * (lead + rec["rho_rdv"]) / den
    comp = -(S * v_hat + abs(S) * eta + np.sin(eps) * (1 + d_max) * v) / z1
    if var["rendezvous_omega"] == "eq14":
        w = comp - rec["rho_rdv"] * s1 - (rec["K_rdv"] + (d_max - d_min) * abs(v) / z1) * eps
    elif var["rendezvous_omega"] == "corrected":
        R = abs(S) * (eta + v_hat * (d_max - d_min) / (1 + d_min)) / z1 + rec["rho_rdv"]
        w = -(S * v_hat / z1 + s1 * R + (1 + d_max) * v * np.sin(eps) / z1 + rec["K_rdv"] * eps) / (1 + d_min)
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            q = np.nan_to_num(z1 * eps / ((d_max - d_min) * abs(v)), nan=0.0)
        w = np.clip(comp - rec["K_rdv"] * eps - q, -rec["omega_max"], rec["omega_max"])
    return v, w


@pytest.mark.parametrize("reading", _READINGS, ids=lambda r: "-".join(r.values()))
def test_laws_compiled_plain_and_by_hand(reading):
    """U1-U3 of every reading at random states, modes and sides (0 included):
    compiled and plain kernels give the same bits, and the paper's formulas
    written out here to 1e-12."""
    rec = scenario.load("paper", overrides=dict(reading, d_min=-0.15, d_max=0.2)).record()
    model = FormationModel(rec)
    n = model.n
    rng = np.random.default_rng(sorted(_READINGS, key=str).index(reading))
    for trial in range(25):
        t = float(rng.uniform(0, 60))
        x = model.initial_state() + rng.normal(scale=2.0, size=9 * n)
        if trial % 5 == 0:
            x[6 * n:] = 0.0                     # v_hat = 0, omega_hat = 0 (v = 0 in eq. 16: saturation)
        modes = rng.integers(0, 3, (1, n))
        sigma = rng.choice([-1.0, 0.0, 1.0], size=(1, n, 2))
        d_c = rng.uniform(0.05, 2.0, (1, n))
        pose = model.leader.state(t)[:3]
        u = both(kernels.laws_kernel, x[None], np.array([pose]), modes, sigma, model._law_prm, model._law_codes,
                 model._delta, model._delta_tilde, d_c, n)
        for i in range(n):
            v, w = _law_by_hand(rec, modes[0, i], x, n, i, pose, sigma[0, i], d_c[0, i])
            assert u[0, 0, i] == pytest.approx(v, rel=1e-12, abs=1e-15), (trial, i)
            assert u[0, 1, i] == pytest.approx(w, rel=1e-12, abs=1e-15), (trial, i)


def test_laws_batch_with_per_run_readings():
    """A batch whose runs have different parameters and readings: each run's
    control equals the run's own alone, bit for bit."""
    readings = [r for r in _READINGS if r["rendezvous_omega"] != "eq16"]
    recs = [scenario.load("paper", overrides=dict(r, seed=k, K_f=1.0 + 0.1 * k)).record()
            for k, r in enumerate(readings)]
    batch = FormationModel(recs)
    n, B = batch.n, batch.B
    rng = np.random.default_rng(7)
    X = batch.initial_state() + rng.normal(scale=1.5, size=(B, 9 * n))
    modes = rng.integers(0, 2, (B, n))
    sigma = rng.choice([-1.0, 0.0, 1.0], size=(B, n, 2))
    got = batch.control(3.0, X, batch.p, modes, sigma)
    for b in (0, B // 2, B - 1):
        alone = FormationModel(recs[b]).control(3.0, X[b].copy(), recs[b], modes[b], sigma[b])
        assert alone.tobytes() == got[b].tobytes()


@pytest.mark.parametrize("batched", [False, True])
def test_plant_step_is_the_engines_rk4_of_the_plant(batched):
    """``FormationModel.plant_step`` (one call) gives the engine's RK4 of
    ``plant`` (four calls) bit for bit (hybrid.System(plant_step=...)), and
    the plain RK4 kernel the compiled one's bits."""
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
    X, U = x.reshape(-1, 9 * n), u.reshape(-1, 4, n)
    d = rng.uniform(-0.1, 0.1, (3, len(X), 2, n))
    f = rng.normal(size=(3, len(X), 3 * n))
    both(kernels.rk4_kernel, X, U, d[0], d[1], d[2], f[0], f[1], f[2], *model._gains, n, 0.01)


@pytest.mark.parametrize("band", [0.05, 0.0])
def test_meeting_points_one_run_batch_and_by_hand(band):
    """gamma_i and d_ci of section 3.4: the one-run path and the batch path
    (Neighbours.meeting_points) give the same bits; the kernel compiled and
    plain too; with band 0 the meeting point is the plain mean of the
    participants (by hand)."""
    rng = np.random.default_rng(int(band * 100))
    n, n_o = 4, 2
    nb = geometry.Neighbours(rng.normal(scale=1.0, size=(n_o, 2)), n + 1)
    hits = 0
    for trial in range(150):
        P = rng.normal(scale=1.0 if trial % 4 else 5.0, size=(1, n + 1, 2))
        theta = rng.uniform(-4, 4, (1, n))
        radius = rng.uniform(0.3, 1.2, (1, n))
        sq, clear = nb.dense_block(P)
        got = avoidance_geometry(nb, P, theta, radius, band, clear, sq)
        want = avoidance_geometry(nb, np.concatenate((P, P)), np.concatenate((theta, theta)),
                                  np.concatenate((radius, radius)), np.array([[band], [band]]),
                                  np.concatenate((clear, clear)))
        for g, w in zip(got, want):
            assert g.tobytes() == w[:1].tobytes() and g.tobytes() == w[1:].tobytes()
        hits += int(np.isfinite(got[1]).sum())
        b_idx, i_idx = np.nonzero(clear <= radius)
        c = rng.normal(size=(len(i_idx), 2))
        outs = [(np.zeros((1, n)), np.full((1, n), np.inf)) for _ in range(2)]
        for fn, (g, dc) in zip((kernels.meeting_finish_kernel, plain(kernels.meeting_finish_kernel)), outs):
            fn(c, P, b_idx, i_idx, theta, g, dc)
        assert outs[0][0].tobytes() == outs[1][0].tobytes() and outs[0][1].tobytes() == outs[1][1].tobytes()
        if band == 0.0:
            pts = np.concatenate((P[0], nb.obstacles))
            for i in np.flatnonzero(np.isfinite(got[1][0])):
                near = np.hypot(*(pts - P[0, i + 1]).T) <= radius[0, i]
                rel = pts[near].mean(axis=0) - P[0, i + 1]
                assert got[1][0, i] == pytest.approx(np.hypot(*rel), rel=1e-12, abs=1e-15)
                gam = np.angle(np.exp(1j * (theta[0, i] - np.arctan2(rel[1], rel[0]) - np.pi)))
                assert abs(np.angle(np.exp(1j * (got[0][0, i] - gam)))) < 1e-9
    assert hits > 50                     # the comparison saw many participants


def test_participation_weights_by_hand():
    d = np.array([0.0, 0.5, 0.95, 1.0, 1.5, np.nan])
    assert np.array_equal(geometry.participation_weights(d, 1.0, 0.0)[:5], [1, 1, 1, 1, 0])
    w = geometry.participation_weights(d, 1.0, 0.1)
    assert w[:5] == pytest.approx([1.0, 1.0, 0.5, 0.0, 0.0]) and np.isnan(w[5])
    per_row = geometry.participation_weights(np.array([[0.95], [0.95]]), 1.0, np.array([[0.1], [0.0]]))
    assert per_row.ravel() == pytest.approx([0.5, 1.0])


def test_positions_and_bearing_compiled_plain_and_numpy():
    """Positions (leader first) and z_1i, alpha_i of eq. 2, for one run and a
    batch with two leader paths: the kernels' bits, compiled and plain, are
    numpy's hypot and arctan2 of ``leader - follower``."""
    recs = [scenario.load("paper", overrides={"seed": k}).record() for k in range(3)]
    recs[2]["leader"] = {"start": [1.0, -2.0, 0.3], "segments": [[60.0, 0.2, 0.05]]}
    rng = np.random.default_rng(11)
    for model in (FormationModel(recs[0]), FormationModel(recs)):
        n = model.n
        X = (model.initial_state() + rng.normal(scale=2.0, size=model.initial_state().shape)).reshape(-1, 9 * n)
        for t in (0.0, 12.345, 59.99):
            pose = np.array([FormationModel(r).leader.state(t)[:3] for r in model.records])
            P = both(kernels.positions_kernel, X, pose, n)
            assert np.array_equal(P[:, 0], pose[:, :2]) and np.array_equal(P[:, 1:, 0], X[:, :n])
            z1, alpha = both(kernels.bearing_kernel, X, pose, n)
            dx, dy = pose[:, :1] - X[:, :n], pose[:, 1:2] - X[:, n:2 * n]
            assert z1.tobytes() == np.hypot(dx, dy).tobytes() and alpha.tobytes() == np.arctan2(dy, dx).tobytes()


@pytest.mark.parametrize("omega", ["eq14", "eq16"])
def test_all_surfaces_equal_the_surface_functions_and_numpy(omega):
    """``FormationModel.all_surfaces`` (one kernel call) gives each
    location's own surface functions, and numpy's sin/cos of the angles,
    bit for bit; one run and a batch; the kernel compiled and plain."""
    from formation_model.supervisor import build_automaton
    recs = [scenario.load("paper", overrides={"seed": k, "rendezvous_omega": omega, "kappa": 0.3 + 0.1 * k}).record()
            for k in range(3)]
    rng = np.random.default_rng(5)
    for model in (FormationModel(recs[0]), FormationModel(recs)):
        locations = build_automaton(model).locations
        n = model.n
        for _ in range(12):
            x = model.initial_state() + rng.normal(scale=1.0, size=model.initial_state().shape)
            modes = rng.integers(0, 3, (model.B, n) if model.batched else n)
            t = float(rng.uniform(0, 60))
            got = model.all_surfaces(t, x, model.p, modes)
            M, G, X = modes.reshape(-1, n), got.reshape(-1, n, 2), x.reshape(-1, 9 * n)
            gamma = rng.uniform(-4, 4, M.shape)
            pose = np.array([FormationModel(r).leader.state(t)[:3] for r in model.records])
            both(kernels.surfaces_kernel, X, pose, M, gamma, model._gates, n)
            for b in range(len(M)):
                th_L = pose[b, 2]
                for i in range(n):
                    for j, s in enumerate(locations[M[b, i]].surfaces):
                        want = np.asarray(s(t, x, model.p)).reshape(-1, n)[b, i]
                        assert G[b, i, j].tobytes() == want.tobytes(), (b, i, j)
                    th = X[b, 2 * n + i]
                    alpha = np.arctan2(pose[b, 1] - X[b, n + i], pose[b, 0] - X[b, i])
                    if M[b, i] == 0:
                        assert G[b, i, 0] == np.sin(th_L - th) and G[b, i, 1] == np.cos(alpha - th_L)
                    elif M[b, i] == 1:
                        cos_kappa = np.cos(model.records[b]["kappa"] * np.pi / 2)
                        assert G[b, i, 0] == np.cos(th - alpha) - cos_kappa and G[b, i, 1] == np.sin(th - alpha)


def test_scalar_helpers_follow_numpy():
    """IEEE division (bits), NaN-propagating max/min and sign: the helpers give numpy's values,
    plain and compiled (max/min of +0 and -0 may pick either zero, as numpy's own SIMD loops do)."""
    from formation_model import scalar
    vals = [0.0, -0.0, 1.5, -2.0, np.inf, -np.inf, np.nan]

    def same(a, b):
        return (a == b) or (np.isnan(a) and np.isnan(b))

    with np.errstate(divide="ignore", invalid="ignore"):
        for a in vals:
            for fn in (scalar.sign, plain(scalar.sign)):
                assert np.float64(fn(a)).tobytes() == np.sign(np.float64(a)).tobytes()
            for b in vals:
                want = np.divide(np.float64(a), np.float64(b))
                for fn in (scalar.divide, plain(scalar.divide)):
                    assert np.float64(fn(a, b)).tobytes() == want.tobytes(), (a, b)
                for fn, ref in ((scalar.maximum, np.maximum), (scalar.minimum, np.minimum)):
                    for f in (fn, plain(fn)):
                        assert same(f(a, b), ref(np.float64(a), np.float64(b))), (fn.__name__, a, b)


_TRACE = """
import sys, numpy as np, formation_model as fm
from formation_model import scalar
out = {}
for sem, duration in (("sampled", 60.0), ("continuous", 4.0)):
    tr = fm.simulate_scenario(fm.scenario.load("paper", overrides={"duration": duration}), semantics=sem)
    out.update({f"{sem}_{k}": np.asarray(getattr(tr, k)) for k in ("t", "x", "modes", "j")})
    out[f"{sem}_status"] = np.array(tr.status)
out["compiled"] = np.array(scalar.ENABLED)
np.savez(sys.argv[1], **out)
"""


def test_whole_trace_numba_on_and_off(tmp_path):
    """The ``paper`` trace, sampled (the whole 60 s) and continuous (4 s),
    run in two processes with FORMATION_NUMBA=1 and =0: the same bits.
    Without numba both processes run the plain functions, and the test
    checks that FORMATION_NUMBA=0 changes nothing else."""
    procs = {}
    for flag in ("1", "0"):
        env = dict(os.environ, FORMATION_NUMBA=flag)
        procs[flag] = subprocess.Popen([sys.executable, "-c", _TRACE, str(tmp_path / f"numba{flag}.npz")], env=env,
                                       cwd=ROOT, stderr=subprocess.PIPE, text=True)
    for proc in procs.values():
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
    on, off = np.load(tmp_path / "numba1.npz"), np.load(tmp_path / "numba0.npz")
    # FORMATION_NUMBA=1 compiles whenever numba is installed (whatever this process was started with)
    assert not bool(off["compiled"]) and bool(on["compiled"]) == (importlib.util.find_spec("numba") is not None)
    assert str(on["sampled_status"]) == "finished" and len(on["sampled_t"]) > 6000
    assert len(on["continuous_t"]) > 100
    for key in on.files:
        if key != "compiled":
            assert on[key].shape == off[key].shape and on[key].tobytes() == off[key].tobytes(), key
