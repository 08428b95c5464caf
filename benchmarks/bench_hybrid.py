"""Benchmark of the hybrid engine: sliding treatments and event location.

Run: ``python benchmarks/bench_hybrid.py`` (prints a table).

1. Relay ``x' = -sign(x) + 0.5 sin t``, ``x(0) = 1``, over 20 s: right-hand-side
   evaluations, wall time and reaching-time error (exact value from
   ``brentq`` on ``1 - t + 0.5 (1 - cos t) = 0``) for Filippov sliding, the
   boundary layer and plain chattering integration.
2. Thermostat with hysteresis over 10 s: event location versus a fixed
   small step with guards checked after each step (``Sampled`` with
   ``ts = 1e-3``), error of the first switching time ``ln(20/18)``.
3. Batched sampled-data throughput (``simulate_batch``): a family of 3
   thermostats per run (hysteresis edges, one discontinuity surface in
   ``on``), per-run set points, 10 s at ``ts = 0.01`` (1000 samples), for
   batches of 1, 10, 100, 1000 runs: runs per second and microseconds per
   run-sample, against the same runs with single-run callbacks (the engine
   calls them once per run) and a plain per-run Python loop of the same
   closed loop (the reference: what a hand-written script costs).
   Numbers depend on the machine's load; ratios are taken in one process.
4. Filippov sliding overhead: a family of ``k = 1, 2, 3`` relays
   ``x_i' = -sign(x_i) + a_i sin t`` (``|a_i| < 1``: all reach ``x_i = 0`` and
   slide on it together) over 200 s, best of `SLIDE_REPEATS` runs. Each solver evaluation while sliding on
   ``m`` surfaces costs ``1 + m`` flow evaluations and ``2 (1 + m)`` surface
   evaluations (the equivalent ``sigma``, ``hybrid.filippov``); the engine's
   own cost is the wall time minus those callbacks, timed on their own in a
   plain loop of the same counts (the reference, in the same run).
"""

import math
import time

import numpy as np
from scipy.optimize import brentq

import hybrid


def relay():
    return hybrid.Automaton("relay", [hybrid.Location(
        "on", flow=lambda t, x, p, s: [-s[0] + 0.5 * np.sin(t)], surfaces=[lambda t, x, p: x[0]])])


def first_crossing(tr):
    k = int(np.argmax(tr.x[:, 0] <= 0.0))
    t0, t1, x0, x1 = tr.t[k - 1], tr.t[k], tr.x[k - 1, 0], tr.x[k, 0]
    return t0 + (t1 - t0) * x0 / (x0 - x1)


def temperature(t, x, p):
    return x[0]


def thermostat():
    return hybrid.Automaton("th", [
        hybrid.Location("off", control=lambda t, x, p: 0.0, flow=lambda t, x, p, u: [-x[0]]),
        hybrid.Location("on", control=lambda t, x, p: 0.0, flow=lambda t, x, p, u: [30.0 - x[0]])],
        [hybrid.Edge("off", "on", hybrid.below(temperature, 18.0)),
         hybrid.Edge("on", "off", hybrid.above(temperature, 22.0))])


def timed(fn):
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def main():
    rows = []
    exact = brentq(lambda t: 1 - t + 0.5 * (1 - math.cos(t)), 0.1, 5.0, xtol=1e-15)
    cases = [("filippov", dict(sliding="filippov")),
             ("boundary_layer w=1e-3", dict(sliding="boundary_layer", boundary_width=1e-3)),
             ("none rtol=atol=1e-4", dict(sliding="none", rtol=1e-4, atol=1e-4)),
             ("none rtol=atol=1e-5", dict(sliding="none", rtol=1e-5, atol=1e-5))]
    for name, kw in cases:
        tr, wall = timed(lambda: hybrid.simulate(relay(), [1.0], "on", (0.0, 20.0),
                                                 semantics=hybrid.Continuous(**kw)))
        if kw["sliding"] == "filippov":
            err = abs(tr.sliding[0].start - exact)
        elif kw["sliding"] == "none":
            err = abs(first_crossing(tr) - exact)
        else:
            err = float("nan")
        rows.append(("relay 20 s", name, tr.stats["nfev"], wall, err, tr.status))
    t_sw = math.log(20 / 18)
    tr, wall = timed(lambda: hybrid.simulate(thermostat(), [20.0], "off", (0.0, 10.0)))
    rows.append(("thermostat 10 s", "event location (RK45)", tr.stats["nfev"], wall,
                 abs(tr.events[0].t - t_sw), tr.status))
    tr, wall = timed(lambda: hybrid.simulate(thermostat(), [20.0], "off", (0.0, 10.0),
                                             semantics=hybrid.Sampled(ts=1e-3)))
    rows.append(("thermostat 10 s", "fixed step 1e-3, guards per step", tr.stats["nfev"], wall,
                 abs(tr.events[0].t - t_sw), tr.status))
    print(f"{'system':<16} {'treatment':<34} {'RHS evals':>10} {'wall [s]':>9} {'time error [s]':>15}  status")
    for sysname, name, nfev, wall, err, status in rows:
        print(f"{sysname:<16} {name:<34} {nfev:>10d} {wall:>9.4f} {err:>15.3e}  {status}")
    fil, naive = rows[0][2], rows[2][2]
    print(f"\nrelay: 'none' (1e-4) needs {naive / fil:.0f}x the RHS evaluations of 'filippov' (target >= 100x)")


N_AGENTS, TS, T_END = 3, 0.01, 10.0


def level(key, batched):
    """Per-run threshold: a scalar alone, ``(m, 1)`` for a batch of runs."""
    if batched:
        return lambda p: p[key][:, None]
    return lambda p: p[key]


def family(batched):
    """3 thermostats; ``on`` has the surface ``x - 25`` entering its flow."""
    def temp(t, x, p):
        return x

    def mid(t, x, p):
        return x - 25.0
    aut = hybrid.Automaton("th", [hybrid.Location("off"), hybrid.Location("on", surfaces=[mid])], [
        hybrid.Edge("off", "on", hybrid.below(temp, level("low", batched)), name="heat"),
        hybrid.Edge("on", "off", hybrid.above(temp, level("high", batched)), name="cool")], copies=N_AGENTS)

    def flow(t, x, p, m, s):
        return np.where(m == 1, 30.0 - x - 0.1 * s[..., 0], -x)
    return hybrid.System(aut, flow=flow, batched=batched)


def batch_params(n):
    rng = np.random.default_rng(1)
    return [{"low": float(lo), "high": float(lo + 4.0)} for lo in rng.uniform(15.0, 19.0, n)]


def plain_loop(x0, p):
    """The same closed loop by hand: ZOH sigma, RK4 of the flow, urgent edges."""
    x = np.array(x0, dtype=float)
    on = np.zeros(N_AGENTS, dtype=bool)
    low, high = p["low"], p["high"]
    n_sw = 0
    for _ in range(int(round(T_END / TS))):
        for i in range(N_AGENTS):
            if not on[i] and x[i] <= low:
                on[i], n_sw = True, n_sw + 1
            elif on[i] and x[i] >= high:
                on[i], n_sw = False, n_sw + 1
        sg = np.where(on, np.sign(x - 25.0), 0.0)

        def f(y):
            return np.where(on, 30.0 - y - 0.1 * sg, -y)
        k1 = f(x)
        k2 = f(x + TS / 2 * k1)
        k3 = f(x + TS / 2 * k2)
        k4 = f(x + TS * k3)
        x = x + TS / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return n_sw


def batch_main():
    n_samples = int(round(T_END / TS))
    print(f"\nbatched sampled-data throughput: {N_AGENTS} thermostats per run, {n_samples} samples")
    print(f"{'runs':>6} {'batched [runs/s]':>17} {'us/run-sample':>14} {'per-run cb [runs/s]':>20} "
          f"{'plain loop [runs/s]':>20}")
    sem = hybrid.Sampled(ts=TS)
    for B in (1, 10, 100, 1000):
        params = batch_params(B)
        x0 = np.full((B, N_AGENTS), 20.0)
        _, wall = timed(lambda: hybrid.simulate_batch(family(True), x0, "off", (0.0, T_END), params=params,
                                                      semantics=sem, reduce=lambda tr: tr.status))
        n_ref = min(B, 10)
        _, wall_cb = timed(lambda: hybrid.simulate_batch(family(False), x0[:n_ref], "off", (0.0, T_END),
                                                         params=params[:n_ref], semantics=sem,
                                                         reduce=lambda tr: tr.status))
        _, wall_plain = timed(lambda: [plain_loop(x0[b], params[b]) for b in range(n_ref)])
        print(f"{B:>6d} {B / wall:>17.1f} {1e6 * wall / (B * n_samples):>14.2f} {n_ref / wall_cb:>20.1f} "
              f"{n_ref / wall_plain:>20.1f}")


SLIDE_T_END, SLIDE_REPEATS = 200.0, 3


def relay_family(k):
    """``k`` relays ``x_i' = -sign(x_i) + a_i sin t`` with call counters."""
    amp = 0.5 + 0.1 * np.arange(k)
    calls = {"flow": 0, "surface": 0}

    def surface(t, x, p):
        calls["surface"] += 1
        return x

    def flow(t, x, p, m, s):
        calls["flow"] += 1
        return -s[:, 0] + amp * np.sin(t)
    aut = hybrid.Automaton("relay", [hybrid.Location("on", surfaces=[surface], surface_names=["x"])], copies=k)
    return hybrid.System(aut, flow=flow), flow, surface, calls


def sliding_main():
    print(f"\nFilippov sliding overhead: k relays sliding together, {SLIDE_T_END:g} s")
    print(f"{'k':>3} {'RHS evals':>10} {'surface evals':>14} {'wall [s]':>9} {'callbacks [s]':>14} "
          f"{'engine us/RHS eval':>19}  sliding")
    for k in (1, 2, 3):
        system, flow, surface, calls = relay_family(k)
        x0 = 0.5 + 0.2 * np.arange(k)
        wall = math.inf
        for _ in range(SLIDE_REPEATS):
            calls["flow"] = calls["surface"] = 0
            tr, w = timed(lambda: hybrid.simulate(system, x0, "on", (0.0, SLIDE_T_END)))
            wall = min(wall, w)
        n_flow, n_surf = calls["flow"], calls["surface"]
        sg, x = np.zeros((k, 1)), np.array(x0)
        t_cb = min(timed(lambda: ([flow(1.0, x, None, None, sg) for _ in range(n_flow)],
                                  [surface(1.0, x, None) for _ in range(n_surf)]))[1]
                   for _ in range(SLIDE_REPEATS))
        print(f"{k:>3d} {tr.stats['nfev']:>10d} {n_surf:>14d} {wall:>9.4f} {t_cb:>14.4f} "
              f"{1e6 * (wall - t_cb) / tr.stats['nfev']:>19.1f}  {len(tr.sliding)} intervals, {tr.status}")


if __name__ == "__main__":
    main()
    batch_main()
    sliding_main()
