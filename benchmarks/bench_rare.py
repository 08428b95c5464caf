"""Benchmark of rare events and sensitivity: ``python benchmarks/bench_rare.py [--quick]``.

On the ``paper`` scenario over 2 s of sampled time, initial positions uniform
in +-0.1 m (``poses=0.1``, 6 coordinates), the requirement "followers 0 and 1
stay farther apart than L" (``--rare min_separation:0 --level L``: the
closest approach within the run is a smooth function of the starting
positions):

1. **validation** at ``L = 1.04`` m (``p ~ 2e-2``): a plain ensemble of
   ``ENSEMBLE_RUNS`` runs and its exact Clopper-Pearson interval against the
   subset-simulation estimate with ``N = 500`` per level;
2. **deep level** ``L = 0.96`` m: the estimate with ``N = 1000`` per level,
   its cost, and the plain Monte Carlo runs the same coefficient of variation
   would take (``(1 - p) / (p cv^2)``);
3. **sensitivity**: Sobol indices over ``poses_0, poses_1, poses_2,
   headings`` (``headings=0.2``) with ``N = 64`` base points (384 runs);
4. **synthetic**: the linear limit state at ``p = 1e-6`` over 4 standard
   normals, 100 seeds: how often the stated interval covers the answer, and
   the spread of the estimates against the stated coefficients of variation.

Every campaign runs on a Dask LocalCluster of 2 workers (``WORKERS``) with
the solution check off (its cost is not the subject). ``--quick``: smaller
sizes, a smoke run of about a minute, not the measurement.
"""

import argparse
import csv
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from campaigns import stats
from campaigns.ensemble import run_ensemble
from campaigns.rare import subset_probability, run_rare
from campaigns.sensitivity import run_sensitivity
from formation_model import scenario

WORKERS = 2
PERTURB = ("poses=0.1",)
VALIDATION_LEVEL = 1.04
DEEP_LEVEL = 0.96


def _base():
    return scenario.load("paper", overrides={"duration": 2.0, "semantics": "sampled"})


def validation(tmp, runs, samples):
    base = _base()
    t0 = time.perf_counter()
    run_ensemble(base, runs=runs, perturb=PERTURB, workers=WORKERS, out=tmp / "ens", progress=False,
                 check_rate=0.0)
    t_ens = time.perf_counter() - t0
    with open(tmp / "ens" / "runs.csv", newline="") as fh:
        k = sum(float(r["min_separation_0_margin"]) < VALIDATION_LEVEL for r in csv.DictReader(fh))
    lo, hi = stats.clopper_pearson(k, runs, 0.95)
    t0 = time.perf_counter()
    s = run_rare(base, out=tmp / "rare", runs=samples, level=VALIDATION_LEVEL, bound="min_separation:0",
                 perturb=PERTURB, workers=WORKERS, progress=False, check_rate=0.0, seed=1)
    t_rare = time.perf_counter() - t0
    r = s["rare"]
    print(f"validation L = {VALIDATION_LEVEL} m: plain ensemble {k}/{runs} = {k / runs:.4f}, Clopper-Pearson 95 % "
          f"[{lo:.4f}, {hi:.4f}] ({t_ens:.0f} s); subset simulation {r['probability']:.4f} (cv {r['cv']:.2f}, "
          f"interval [{r['interval'][0]:.4f}, {r['interval'][1]:.4f}]) with {r['simulations']} simulations, "
          f"{len(r['levels'])} levels ({t_rare:.0f} s); estimate inside the CP interval: "
          f"{lo <= r['probability'] <= hi}")


def deep(tmp, samples):
    t0 = time.perf_counter()
    s = run_rare(_base(), out=tmp / "deep", runs=samples, level=DEEP_LEVEL, bound="min_separation:0",
                 perturb=PERTURB, workers=WORKERS, progress=False, check_rate=0.0, seed=2)
    wall = time.perf_counter() - t0
    r = s["rare"]
    print(f"deep L = {DEEP_LEVEL} m: P = {r['probability']:.3g}, cv {r['cv']:.2f} (correlated-levels bound "
          f"{r['cv_upper']:.2f}), interval [{r['interval'][0]:.3g}, {r['interval'][1]:.3g}], "
          f"{r['simulations']} simulations, {len(r['levels'])} levels, {wall:.0f} s; plain Monte Carlo for the "
          f"same cv: {s['plain_mc_runs']} runs; failing runs {[f['run'] for f in r['failing']]}")
    for m in s["messages"]:
        print("  " + m)


def sensitivity(tmp, runs):
    t0 = time.perf_counter()
    s = run_sensitivity(_base(), out=tmp / "sens", runs=runs, perturb=["poses=0.1", "headings=0.2"],
                        workers=WORKERS, progress=False, check_rate=0.0)
    wall = time.perf_counter() - t0
    ev = [e for e in s["indices"] if e["evaluable"]]
    print(f"sensitivity: {s['runs']} runs (N = {s['base_samples']}), {wall:.0f} s, {len(ev)} of "
          f"{len(s['indices'])} outputs evaluable")
    for e in ev:
        if e["output"] in ("min_separation_0", "eq17_z1_envelope_1", "conj5_z1_2", "switches_0"):
            cells = ", ".join(f"{g} S={a:.2f}+-{ca:.2f} ST={b:.2f}+-{cb:.2f}" for g, a, ca, b, cb in
                              zip(e["groups"], e["S1"], e["S1_conf"], e["ST"], e["ST_conf"]))
            print(f"  {e['output']}: {cells}")


def synthetic(seeds, samples):
    import openturns as ot
    from scipy.stats import norm

    d, p = 4, 1e-6
    beta = norm.isf(p)
    res = [subset_probability(lambda X, U: (beta - X.sum(axis=1) / math.sqrt(d), None), ot.Normal(d), 0.0,
                              samples=samples, seed=s) for s in range(seeds)]
    est = np.array([r.probability for r in res])
    cover = sum(r.interval[0] <= p <= r.interval[1] for r in res)
    print(f"synthetic p = 1e-6, N = {samples}, {seeds} seeds: mean {est.mean():.3g}, spread (std/mean) "
          f"{est.std() / est.mean():.2f}, stated cv mean {np.mean([r.cv for r in res]):.2f}, correlated-levels "
          f"bound mean {np.mean([r.cv_upper for r in res]):.2f}; interval covers 1e-6 in {cover}/{seeds}; "
          f"{res[0].simulations} simulations each")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    q = ap.parse_args().quick
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        synthetic(10 if q else 100, 1000)
        validation(tmp, 300 if q else 3000, 100 if q else 500)
        deep(tmp, 200 if q else 1000)
        sensitivity(tmp, 96 if q else 384)
