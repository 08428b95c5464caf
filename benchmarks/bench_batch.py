"""Throughput of sampled-data ``paper`` runs: batches, single runs, large formations.

``python benchmarks/run.py bench_batch`` (or ``python benchmarks/bench_batch.py
[--quick]``) prints one table (issue 9):

1. the reference: a plain hand-written closed loop of ``paper`` (below,
   :func:`plain_loop`), one robot at a time with numpy on scalars, and how
   far its trajectory is from the toolkit's (so that the comparison is fair:
   same closed loop, same parameters);
2. a single sampled ``paper`` run (60 s) against that loop (target <= 1.0x),
   the best of ``REPEATS`` alternate runs of each;
3. runs per second of ``formation_model.simulate_batch`` for batches of 1,
   10, 100 and 1000 runs (60 s each, seeds 0.., initial poses jittered by
   +-0.1 m) on one core, and the ratio to the plain loop's runs per second
   (target >= 100 runs/s at 1000, i.e. >= 30x); the 1000 runs also in chunks
   of ``CHUNK_SIZE``; peak memory of the process after each (target < 2 GB;
   ``resource.getrusage``, whole process);
4. cost per follower-sample of single sampled runs for 3, 30, 300 and 3000
   followers (random placement, no obstacles) and the fitted growth exponent.

``--quick`` shortens every run (6 s instead of 60 s) and stops the batches at
100 runs and the formations at 300 followers: a check that the script works,
not a measurement. Every figure is one measurement in this process: on a
loaded machine say so when quoting it.
"""

import argparse
import math
import resource
import sys
import time

import numpy as np

from formation_model import CHUNK_SIZE, scenario, simulate_batch, simulate_scenario

#: Jitter of the initial positions across the runs of a batch [m] (issue 9).
JITTER = 0.1
#: Position agreement required between the plain loop and the toolkit over
#: the stretch before the first switch of the supervisor [m]: both integrate
#: the same closed loop with RK4 at t_s, so they differ by rounding only; after
#: a switch taken one sample apart the trajectories may separate.
AGREEMENT_TOL = 1e-9
#: Alternate runs of the plain loop and the single toolkit run, best of each.
REPEATS = 3


# ----------------------------------------------------------------------------- plain loop


def plain_loop(rec):
    """The closed loop of ``paper`` written out by hand: one robot at a time.

    Reads the same run record as the toolkit (``Scenario.record()``) and
    implements, with numpy on scalars and no vectorization, what the paper
    describes for the ``paper`` variants (``denominator = literal``,
    ``rendezvous_omega = eq14``, ``eta_v = bound``, ``avoidance_exit =
    corrected``): the supervisor of eq. 7-8 evaluated at every sample, U1
    (eq. 10-12), U2 (eq. 13-14), U3 (eq. 19) with the meeting point of
    section 3.4 (weights fading over ``meeting_band``), ``sign()`` read with
    ``surface_tol`` (zero-order hold), and eq. 1 plus the differentiator of
    section 3.1 integrated by one RK4 step per sample.

    Returns
    -------
    t : ndarray, shape (K + 1,)
    X : ndarray, shape (K + 1, n, 9)
        Per follower ``x, y, theta, xi_1 (3), xi_2 (3)``.
    modes : ndarray of int, shape (K + 1, n)
        0 following, 1 rendezvous, 2 avoidance.
    """
    v = rec["variants"]
    assert (v["denominator"], v["rendezvous_omega"], v["eta_v"], v["avoidance_exit"]) == \
        ("literal", "eq14", "bound", "corrected"), "the plain loop implements the paper variants only"
    ts, T = rec["t_s"], rec["duration"]
    d_min, d_max, eta = rec["d_min"], rec["d_max"], rec["eta_bar"]
    den = 1.0 - d_min
    expo = (d_max - d_min) / (1.0 - d_min)
    tol = rec["solver"]["surface_tol"]
    cos_kappa = np.cos(rec["kappa"] * np.pi / 2.0)
    cos_k = np.cos(rec["k"] * np.pi)
    robots = [list(r) for r in rec["robots"]]
    n = len(robots)
    obstacles = [tuple(o) for o in rec["obstacles"]]
    delta, delta_t, Delta = rec["delta"], rec["delta_tilde"], rec["Delta"]
    lam, Lam, band = rec["lambda"], rec["Lambda"], rec["meeting_band"]
    # leader: piecewise-constant inputs, closed form per segment
    segs = rec["leader"]["segments"]
    starts, poses = [0.0], [tuple(rec["leader"]["start"])]
    for dur, vl, wl in segs:
        poses.append(_advance(poses[-1], vl, wl, dur))
        starts.append(starts[-1] + dur)

    def leader(t):
        m = 0
        while m + 1 < len(starts) and starts[m + 1] <= t:
            m += 1
        if m >= len(segs):
            return poses[-1]
        return _advance(poses[m], segs[m][1], segs[m][2], t - starts[m])

    # disturbances: the seeded table of section 4, held rand_hold seconds
    table = rec["rand_amp"] * np.random.default_rng(rec["seed"]).random(
        (int(math.floor(T / rec["rand_hold"])) + 1, 2, n))

    def dist(t, i):
        m = min(max(int(t // rec["rand_hold"]), 0), len(table) - 1)
        s = rec["chi"] * math.sin(t)
        return table[m, 0, i] + s, table[m, 1, i] + s

    L0 = leader(0.0)
    state = [[r[0], r[1], r[2], L0[0], L0[1], L0[2], 0.0, 0.0, 0.0] for r in robots]

    def side(s):
        return 0.0 if abs(s) <= tol else float(np.sign(s))

    def geometry(t, i):
        xL, yL, thL = leader(t)
        q = state[i]
        dx, dy = xL - q[0], yL - q[1]
        # other robots (leader included) and obstacles
        others = [(xL, yL)] + [(state[j][0], state[j][1]) for j in range(n) if j != i] + obstacles
        clear = min(np.hypot(q[0] - a, q[1] - b) for a, b in others)
        return np.hypot(dx, dy), np.arctan2(dy, dx), thL, clear, others

    def meeting(i, others, radius):
        q = state[i]
        wx, wy, M = q[0], q[1], 1.0
        for a, b in others:
            w = min(max((radius - np.hypot(a - q[0], b - q[1])) / band, 0.0), 1.0)
            wx, wy, M = wx + w * a, wy + w * b, M + w
        cx, cy = wx / M, wy / M
        gamma_bar = np.arctan2(cy - q[1], cx - q[0])
        return np.hypot(cx - q[0], cy - q[1]), _wrap(q[2] - (gamma_bar + np.pi))

    def control(t, i, mode, z1, alpha, thL, others):
        q = state[i]
        v_hat, w_hat = np.hypot(q[6], q[7]), q[8]
        if mode == 0:
            eps_f = _wrap(thL - q[2])
            s_eps, s_C = side(np.sin(thL - q[2])), side(np.cos(alpha - thL))
            w = (w_hat + (rec["K_f"] * abs(eps_f) + rec["rho_f"] + abs(w_hat) ** expo + eta) * s_eps) / den
            zeta = min(max((z1 - delta[i]) / (delta_t[i] - delta[i]), 0.0), 1.0)
            vv = zeta * s_C * (eta + d_max * v_hat) / den + v_hat if abs(s_eps) < 1.0 else 0.0
            return vv, w
        if mode == 1:
            eps = _wrap(q[2] - alpha)
            C, S = np.cos(alpha - thL), np.sin(alpha - thL)
            s_gate, s_eps = side(np.cos(q[2] - alpha) - cos_kappa), side(np.sin(q[2] - alpha))
            vv = 0.5 * (1.0 + s_gate) * np.cos(eps) * (C * v_hat + abs(C) * eta + rec["rho_rdv"]) / den
            comp = -(S * v_hat + abs(S) * eta + np.sin(eps) * (1.0 + d_max) * vv) / z1
            w = comp - rec["rho_rdv"] * s_eps - (rec["K_rdv"] + (d_max - d_min) * abs(vv) / z1) * eps
            return vv, w
        d_c, gamma = meeting(i, others, Lam[i])
        s_g, s_gate = side(np.sin(gamma)), side(np.cos(gamma) - cos_k)
        vv = 0.5 * rec["v_max"] * (1.0 + s_gate)
        gain = min((rec["v_max"] * (1.0 + d_max) / d_c + rec["rho_2"]) / den, rec["omega_max"])
        return vv, -gain * s_g

    def supervise(geo, modes):
        # guards read the state only: z_1i and the clearance of each follower
        changed = True
        while changed:
            changed = False
            for i in range(n):
                z1, clear = geo[i][0], geo[i][3]
                m = modes[i]
                if m in (0, 1) and clear <= lam[i]:
                    new = 2
                elif m == 0 and clear >= lam[i] and z1 >= Delta[i]:
                    new = 1
                elif m == 1 and clear >= lam[i] and z1 <= delta[i]:
                    new = 0
                elif m == 2 and clear >= Lam[i]:
                    new = 0 if z1 <= delta[i] else 1
                else:
                    continue
                modes[i], changed = new, True

    def rhs(q, u, f, d1, d2):
        out = [np.cos(q[2]) * (1.0 + d1) * u[0], np.sin(q[2]) * (1.0 + d1) * u[0], (1.0 + d2) * u[1]]
        dxi1, dxi2 = [], []
        for c in range(3):
            e = q[3 + c] - f[c]
            a = np.sqrt(abs(e))
            dxi1.append(-rec["alpha"] * np.sign(e) * a * np.sqrt(a) + q[6 + c])
            dxi2.append(-rec["beta"] * np.sign(e) * a)
        return out + dxi1 + dxi2

    modes = []
    geo = [geometry(0.0, i) for i in range(n)]
    for i in range(n):
        z1, _, _, clear, _ = geo[i]
        modes.append(2 if clear <= lam[i] else (0 if z1 <= delta[i] else 1))
    K = int(math.ceil(T / ts - 1e-9))
    ts_out, X, M = [0.0], [[list(q) for q in state]], [list(modes)]
    for k in range(K):
        t, t1 = k * ts, min((k + 1) * ts, T)
        h = t1 - t
        us = []
        for i in range(n):
            z1, alpha, thL, _, others = geo[i]
            us.append(control(t, i, modes[i], z1, alpha, thL, others))
        # the leader's pose and the disturbances at the three RK4 instants,
        # shared by the followers
        tm = t + h / 2
        inputs = [(leader(tt), [dist(tt, i) for i in range(n)]) for tt in (t, tm, t + h)]
        new = []
        for i in range(n):
            q, u = state[i], us[i]
            (f0, d0), (fm, dm), (f1, d1) = inputs
            k1 = rhs(q, u, f0, *d0[i])
            k2 = rhs([a + h / 2 * b for a, b in zip(q, k1)], u, fm, *dm[i])
            k3 = rhs([a + h / 2 * b for a, b in zip(q, k2)], u, fm, *dm[i])
            k4 = rhs([a + h * b for a, b in zip(q, k3)], u, f1, *d1[i])
            new.append([a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
                        for a, b1, b2, b3, b4 in zip(q, k1, k2, k3, k4)])
        state[:] = new
        # one geometry per follower and sample: the guards now, the control next
        geo = [geometry(t1, i) for i in range(n)]
        supervise(geo, modes)
        ts_out.append(t1)
        X.append([list(q) for q in state])
        M.append(list(modes))
    return np.array(ts_out), np.array(X), np.array(M)


def _advance(q, v, w, tau):
    x, y, th = q
    dth = w * tau
    if dth == 0.0:
        return x + v * tau * math.cos(th), y + v * tau * math.sin(th), th
    r = v / w
    return x + r * (math.sin(th + dth) - math.sin(th)), y - r * (math.cos(th + dth) - math.cos(th)), th + dth


def _wrap(a):
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def agreement(rec, tr, X, modes_plain):
    """Largest position gap [m] between the plain loop and the toolkit before
    either changes a mode, the time of that first change, and whether the
    whole mode sequences agree."""
    n = len(rec["robots"])
    xs = np.asarray(tr.x)
    # the toolkit stores two samples at a jump; keep the last one of each instant
    t = np.asarray(tr.t)
    last = np.r_[t[1:] != t[:-1], True]
    xs, mt = xs[last], np.asarray(tr.modes)[last]
    k = min(len(xs), len(X))
    switched = (mt[1:k] != mt[:k - 1]).any(axis=1) | (modes_plain[1:k] != modes_plain[:k - 1]).any(axis=1)
    change = np.flatnonzero(switched)
    stop = change[0] + 1 if change.size else k
    gap = np.hypot(xs[:stop, :n] - X[:stop, :, 0], xs[:stop, n:2 * n] - X[:stop, :, 1]).max()
    return float(gap), float(t[last][stop - 1]), bool(np.array_equal(mt[:k], modes_plain[:k]))


# ----------------------------------------------------------------------------- runs


def jittered(count, duration, seed=0):
    """``count`` paper scenarios with seeds 0.. and positions jittered by +-JITTER m."""
    rng = np.random.default_rng(seed)
    out = []
    for b in range(count):
        sc = scenario.load("paper", overrides={"seed": b, "duration": duration, "semantics": "sampled"})
        sc.robots = sc.robots + np.column_stack((rng.uniform(-JITTER, JITTER, (sc.n_followers, 2)),
                                                 np.zeros(sc.n_followers)))
        out.append(sc)
    return out


def _row(tr, sc):
    """What a campaign keeps of a run: status, switches, final modes, closest approach."""
    return tr.status, len(tr.events), tuple(np.asarray(tr.modes)[-1].tolist())


def _many(n, duration):
    # Annulus area grows with n so that the density of robots stays about constant.
    r_max = 3.0 * math.sqrt(max(1.0, n / 3.0))
    return scenario.from_dict({
        "base": "paper", "duration": duration, "semantics": "sampled", "obstacles": [],
        "robots": {"random": n, "r_min": 1.5, "r_max": r_max, "placement_seed": 1},
        "params": {"delta": 0.8, "delta_tilde": 1.0, "lambda": 0.5, "Lambda": 0.7,
                   "delta_max": 0.9 + 0.1 * (n + 1)},
    })


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short runs, small sizes: checks the script only")
    # under benchmarks/run.py the command line holds benchmark names: ignored
    args, _ = ap.parse_known_args(argv)
    duration = 6.0 if args.quick else 60.0
    batches = (1, 10, 100) if args.quick else (1, 10, 100, 1000)
    formations = (3, 30, 300) if args.quick else (3, 30, 300, 3000)
    form_duration = 1.0 if args.quick else 2.0
    rows = []

    # warm-up: imports, and numba's compiled plant loaded from its cache
    # (compiled on the first use ever; see formation_model.kernels)
    simulate_scenario(jittered(1, 0.1)[0], semantics="sampled")
    sc = jittered(1, duration)[0]
    rec = sc.record()
    # the loop and the toolkit alternately, REPEATS times, the best of each:
    # on a shared machine a slow phase then hits both, not one of them
    plain_s = single_s = math.inf
    for _ in range(REPEATS):
        start = time.perf_counter()
        t_p, X_p, m_p = plain_loop(rec)
        plain_s = min(plain_s, time.perf_counter() - start)
        start = time.perf_counter()
        tr = simulate_scenario(sc, semantics="sampled")
        single_s = min(single_s, time.perf_counter() - start)
    gap, until, same_modes = agreement(rec, tr, X_p, m_p)
    rows.append(("plain per-robot loop, 1 run", f"{plain_s:.3f} s", f"{1 / plain_s:.2f} runs/s"))
    rows.append(("toolkit single sampled run", f"{single_s:.3f} s",
                 f"{single_s / plain_s:.2f}x plain (target <= 1.0)"))
    rows.append(("agreement before 1st switch", f"{gap:.2e} m",
                 f"until t={until:.2f} s (tol {AGREEMENT_TOL:g}); "
                 f"mode sequences {'equal' if same_modes else 'differ later'}"))

    def peak_mb():
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0

    # the largest batch twice: in chunks of CHUNK_SIZE (memory bounded by a
    # chunk; measured first, since the peak of a process only grows), then
    # as one chunk
    cases = [(B, B) for B in batches[:-1]] + [(batches[-1], CHUNK_SIZE)] * (batches[-1] > CHUNK_SIZE) \
        + [(batches[-1], batches[-1])]
    for B, chunk in cases:
        scs = jittered(B, duration)
        start = time.perf_counter()
        simulate_batch(scs, reduce=_row, chunk_size=chunk)
        wall = time.perf_counter() - start
        rate = B / wall
        name = f"batch of {B} runs" + (f" (chunks of {chunk})" if chunk < B else "")
        rows.append((name, f"{wall:.2f} s", f"{rate:.1f} runs/s, {rate * plain_s:.1f}x plain"
                     + (" (target >= 100 runs/s, >= 30x)" if B == 1000 and chunk == B else "")))
        if B == batches[-1]:
            rows.append(("  peak memory of the process after it", f"{peak_mb():.0f} MB",
                         "ru_maxrss; target < 2048 MB for 1000 runs"))

    per = []
    for n in formations:
        trn = simulate_scenario(_many(n, form_duration))
        samples = len(np.unique(np.asarray(trn.t))) - 1
        cost = trn.stats["wall_time_s"] / (samples * n)
        per.append(cost)
        rows.append((f"{n} followers, {form_duration:g} s", f"{trn.stats['wall_time_s']:.3f} s",
                     f"{cost * 1e6:.2f} us per follower-sample ({trn.status})"))
    slope = np.polyfit(np.log(formations), np.log([c * n for c, n in zip(per, formations)]), 1)[0]
    rows.append(("growth exponent of time per sample in N", f"{slope:.2f}", f"fit over {formations}"))

    print(f"sampled paper, {duration:g} s per run (numbers measured in this process; say 'under load' "
          "when the machine is shared)")
    print(f"{'case':40s} {'value':>12s}  detail")
    for name, value, detail in rows:
        print(f"{name:40s} {value:>12s}  {detail}")
    if gap > AGREEMENT_TOL:
        print(f"WARNING: the plain loop differs from the toolkit by {gap:.2e} m before the first switch: "
              "the comparison is not of the same closed loop")


if __name__ == "__main__":
    # no sys.exit: benchmarks/run.py runs the next benchmark after this one
    main(sys.argv[1:])
