"""Benchmark of the hybrid engine: sliding treatments and event location.

Run: ``python benchmarks/bench_hybrid.py`` (prints a table).

1. Relay ``x' = -sign(x) + 0.5 sin t``, ``x(0) = 1``, over 20 s: right-hand-side
   evaluations, wall time and reaching-time error (exact value from
   ``brentq`` on ``1 - t + 0.5 (1 - cos t) = 0``) for Filippov sliding, the
   boundary layer and plain chattering integration.
2. Thermostat with hysteresis over 10 s: event location versus a fixed
   small step with guards checked after each step (``Sampled`` with
   ``ts = 1e-3``), error of the first switching time ``ln(20/18)``.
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


if __name__ == "__main__":
    main()
