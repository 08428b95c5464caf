"""Benchmark of the formation model: ``python benchmarks/bench_formation.py``.

Prints a table: wall time (simulation only, ``trace.stats['wall_time_s']``)
and RHS evaluations of ``paper`` (60 s) in both semantics, then sampled-data
time per simulated second for N = 3, 30, 300 followers (10 s each; random
placement, no obstacles) and the fitted growth exponent of that time in N.
Targets: sampled paper < 0.2 s, continuous paper < 3 s, 300 followers
10 s sampled < 5 s, exponent <= 1.2. Last, where the time of continuous
``paper`` goes: one more run under ``cProfile``, self time by package (the
model's callbacks, the engine, scipy's solver, numpy; time inside the compiled
kernels counts as the model's), and the accepted steps and RHS evaluations
per step.
"""

import cProfile
import math
import pstats

import numpy as np

from formation_model import scenario, simulate_scenario


def _many(n, duration):
    # Annulus area grows with n so that the density of robots stays about constant.
    r_max = 3.0 * math.sqrt(max(1.0, n / 3.0))
    return scenario.from_dict({
        "base": "paper", "duration": duration, "semantics": "sampled", "obstacles": [],
        "robots": {"random": n, "r_min": 1.5, "r_max": r_max, "placement_seed": 1},
        "params": {"delta": 0.8, "delta_tilde": 1.0, "lambda": 0.5, "Lambda": 0.7,
                   "delta_max": 0.9 + 0.1 * (n + 1)},
    })


def main():
    rows = []
    for sem in ("sampled", "continuous"):
        tr = simulate_scenario(scenario.load("paper"), semantics=sem)
        rows.append((f"paper 60 s {sem}", tr.stats["wall_time_s"], tr.stats["nfev"], tr.status))
    per_second = []
    sizes = (3, 30, 300)
    for n in sizes:
        tr = simulate_scenario(_many(n, 10.0))
        wall = tr.stats["wall_time_s"]
        per_second.append(wall / 10.0)
        rows.append((f"{n} followers 10 s sampled", wall, tr.stats["nfev"], tr.status))
    slope = np.polyfit(np.log(sizes), np.log(per_second), 1)[0]
    slope_hi = math.log(per_second[2] / per_second[1]) / math.log(10.0)
    print(f"{'case':32s} {'wall_time_s':>12s} {'rhs_evals':>10s}  status")
    for name, wall, nfev, status in rows:
        print(f"{name:32s} {wall:12.3f} {nfev:10d}  {status}")
    for n, s in zip(sizes, per_second):
        print(f"sampled time per simulated second, N = {n:3d}: {s:.4f} s")
    print(f"growth exponent in N (fit over 3, 30, 300): {slope:.2f}; between 30 and 300: {slope_hi:.2f}")
    profile_continuous()


#: Packages the continuous profile is split into, by the path of each function.
PROFILE_GROUPS = (("formation_model", "model callbacks (formation_model)"), ("hybrid", "engine (hybrid)"),
                  ("scipy", "solver and root finding (scipy)"), ("numpy", "numpy (Python level)"))


def profile_continuous():
    """Self time of one continuous ``paper`` run by package (cProfile adds
    overhead per Python call, so the split, not the total, is the result)."""
    prof = cProfile.Profile()
    prof.enable()
    tr = simulate_scenario(scenario.load("paper"), semantics="continuous")
    prof.disable()
    totals = dict.fromkeys([label for _, label in PROFILE_GROUPS] + ["other (builtins)"], 0.0)
    stats = pstats.Stats(prof).stats
    for (path, _, _), (_, _, tottime, _, _) in stats.items():
        label = next((lab for key, lab in PROFILE_GROUPS if f"/{key}/" in path), None)
        totals[label or "other (builtins)"] += tottime
    whole = sum(totals.values())
    steps = tr.stats["nstep"]
    print(f"continuous paper under cProfile: {whole:.2f} s profiled, {steps} accepted steps, "
          f"{tr.stats['nfev']} RHS evaluations ({tr.stats['nfev'] / max(steps, 1):.1f} per step)")
    for label, seconds in totals.items():
        print(f"  {label:44s} {100 * seconds / whole:5.1f} %")


if __name__ == "__main__":
    main()
