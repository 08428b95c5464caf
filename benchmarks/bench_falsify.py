"""Benchmark of falsification: ``python benchmarks/bench_falsify.py [--quick]``.

Three falsification problems on the ``paper`` scenario (60 s, sampled time),
each a requirement the nominal run satisfies with a small margin and a
declared search space:

============  =====================================================  ===================  ========
problem       requirement                                            search space         nominal
============  =====================================================  ===================  ========
clearance     ``always(clearance_1 >= 0.25)`` (follower 1's closest  ``poses=0.02``       +0.075 m
              approach, 0.325 m at t = 47 s near an obstacle)        (6 coordinates)
following     ``always((mode_1 < 0.5) implies (z1_1 <= 1.15))``: the ``disturbance=2``    +0.069 m
              following zone tightened to 1.15 m (nominal largest   (12 coordinates)
              z1_1 while following: 1.081 m; Delta_1 = 1.74 m)
eq20          ``--bound eq20_gamma_envelope:2``: eq. 20's avoidance  ``headings=0.1``     0 (rad)
              orientation envelope for follower 2                    (3 coordinates)
============  =====================================================  ===================  ========

The eq. 20 robustness is 0 on every run whose envelope holds (the envelope
equals ``|gamma_i|`` at each activation by construction), so that problem is
a plateau an optimizer cannot descend: it measures search, not descent.

For each problem and optimizer (uniform random, differential evolution,
CMA-ES): falsification rate over the trials, median and mean simulations of
the falsified trials, wall time. Targets (issue 10): every problem falsified
in 10 of 10 trials within 300 simulations by the best optimizer, and at least
3x fewer median simulations than uniform random where random succeeds.

Also the cost of one rtamt robustness evaluation on a 6 000-sample trace
against one simulation: whether a vectorized monitor of our own would pay.

``--quick`` runs 1 trial of 10 simulations per problem and optimizer (a
smoke run of a few minutes, not a measurement of the targets).
"""

import argparse
import statistics
import time

from campaigns.falsify import FalsifySpec, run_falsification
from campaigns.stl import compile_requirement, trace_signals
from formation_model import scenario, simulate_scenario

#: (name, over, bound, spec) of the three problems (module docstring).
PROBLEMS = (
    ("clearance", ("poses=0.02",), None, "always(clearance_1 >= 0.25)"),
    ("following", ("disturbance=2",), None, "always((mode_1 < 0.5) implies (z1_1 <= 1.15))"),
    ("eq20", ("headings=0.1",), "eq20_gamma_envelope:2", None),
)
OPTIMIZERS = ("random", "de", "cma")
#: Formulas timed on the 6 000-sample paper trace: an unbounded one, a
#: nested bounded one (the window makes rtamt's offline monitor O(n w)).
TIMED_FORMULAS = ("always(clearance_1 >= 0.3)",
                  "always((mode_1 < 0.5) implies (z1_1 <= 1.1))",
                  "always[0:50](eventually[0:10](z1_0 <= 1.5))")


def rtamt_cost(repeat=3):
    """Seconds per robustness evaluation of :data:`TIMED_FORMULAS` and per simulation."""
    sc = scenario.load("paper", overrides={"semantics": "sampled"})
    t0 = time.perf_counter()
    trace = simulate_scenario(sc)
    sim = time.perf_counter() - t0
    t0 = time.perf_counter()
    grid, values = trace_signals(trace)
    sig = time.perf_counter() - t0
    rows = []
    for formula in TIMED_FORMULAS:
        req = compile_requirement(formula, sc.n_followers, sc.params["t_s"])
        req.robustness(grid, values)  # parse once (cached), as in a campaign
        t0 = time.perf_counter()
        for _ in range(repeat):
            req.robustness(grid, values)
        rows.append((formula, (time.perf_counter() - t0) / repeat))
    return len(grid), sim, sig, rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1 trial of 10 simulations per problem and optimizer")
    ap.add_argument("--trials", type=int, default=None)
    ap.add_argument("--budget", type=int, default=None)
    ap.add_argument("--problems", nargs="*", default=[p[0] for p in PROBLEMS])
    ap.add_argument("--optimizers", nargs="*", default=list(OPTIMIZERS))
    ap.add_argument("--workers", type=int, default=1)
    # parse_known_args: benchmarks/run.py passes the benchmark names through sys.argv
    args, _ = ap.parse_known_args(argv)
    trials = args.trials or (1 if args.quick else 10)
    budget = args.budget or (10 if args.quick else 300)

    n, sim, sig, rows = rtamt_cost()
    print(f"rtamt on a {n}-sample trace (one simulation {sim:.3f} s, signals and resampling {sig:.3f} s):")
    for formula, cost in rows:
        print(f"  {cost * 1e3:8.1f} ms  ({cost / sim:5.1%} of a simulation)  {formula}")

    raw = scenario.to_raw(scenario.load("paper", overrides={"semantics": "sampled"}))
    print(f"\nfalsification, {trials} trial(s) x budget {budget}, paper 60 s sampled, workers {args.workers}")
    print(f"{'problem':<10} {'optimizer':<8} {'rate':>6} {'median':>7} {'mean':>7} {'best rob.':>10} {'wall s':>8}")
    for name, over, bound, spec in PROBLEMS:
        if name not in args.problems:
            continue
        medians = {}
        for opt in args.optimizers:
            fs = FalsifySpec(raw, "sampled", over, bound, spec, opt, budget, trials, seed=2015)
            t0 = time.perf_counter()
            res = run_falsification(fs, workers=args.workers)
            wall = time.perf_counter() - t0
            sims = [tr["simulations"] for tr in res.trials if tr["falsified"]]
            rate = len(sims) / trials
            med = statistics.median(sims) if sims else None
            medians[opt] = med
            best = min(tr["best_robustness"] for tr in res.trials)
            print(f"{name:<10} {opt:<8} {rate:>6.0%} {med if med is not None else '-':>7} "
                  f"{(f'{statistics.mean(sims):.1f}' if sims else '-'):>7} {best:>10.4g} {wall:>8.1f}", flush=True)
        if medians.get("random"):
            for opt in ("de", "cma"):
                if medians.get(opt):
                    print(f"{'':<10} random/{opt} median ratio {medians['random'] / medians[opt]:.2f} (target >= 3)")


if __name__ == "__main__":
    main()
