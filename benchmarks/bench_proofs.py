"""Timings of ``proofs``: one parameter check, a 200 x 200 margin grid.

Run with ``python benchmarks/bench_proofs.py``; prints a table (median of
repeated runs, after import and a warm-up call that compiles the caches).
"""
import statistics
import sys
import time
from pathlib import Path

import numpy as np

# run from a checkout without installing: the repository root holds the package
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import proofs  # noqa: E402

PARAMS = {"n_followers": 3, "n_obstacles": 2, "d_min": -0.1, "d_max": 0.6,
          "v_L_max": 0.5, "omega_L_max": 0.5, "v_max": 2.0, "omega_max": 30.0,
          "K_f": 5.0, "rho_f": 0.01, "rho_1": 2.0, "rho_rdv": 0.1, "K_rdv": 1.0,
          "kappa": 0.5, "rho_2": 0.1, "k": 0.9, "delta": [0.8, 0.9, 1.0],
          "Lambda": [1.5] * 3, "lambda": [0.5] * 3, "delta_tilde": [1.2] * 3,
          "eta_bar": 0.05}
VARIANTS = {"denominator": "corrected"}


def timed(fn, repeat):
    fn()
    runs = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - t)
    return statistics.median(runs)


def main():
    grid = {"K_f": np.linspace(0.5, 10, 200), "rho_f": np.logspace(-3, 0, 200)}
    cases = [
        ("check, conditions + derived", 50,
         lambda: proofs.check(PARAMS, VARIANTS, lemmas=False, feasibility=False)),
        ("check, + lemma checks", 5,
         lambda: proofs.check(PARAMS, VARIANTS, feasibility=False)),
        ("check, + joint feasibility", 1, lambda: proofs.check(PARAMS, VARIANTS)),
        ("margins_grid 200 x 200 (K_f, rho_f)", 10,
         lambda: proofs.margins_grid(PARAMS, VARIANTS, grid)),
    ]
    width = max(len(name) for name, _, _ in cases)
    print(f"{'case'.ljust(width)}  {'median [ms]':>12}  runs")
    for name, repeat, fn in cases:
        print(f"{name.ljust(width)}  {1e3 * timed(fn, repeat):12.2f}  {repeat}")


if __name__ == "__main__":
    main()
