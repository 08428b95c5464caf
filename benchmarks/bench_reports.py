"""Timings of ``reports``: the per-run bound evaluation campaigns call, and one report.

Run with ``python benchmarks/bench_reports.py`` (or ``python benchmarks/run.py
bench_reports``); prints a table (median of repeated runs after a warm-up
call).  The trace is the 60 s ``paper`` scenario in sampled semantics,
simulated once; the cases split ``reports.registry.evaluate_trace`` into its
parts: the signals of ``formation_model``, the derived quantities of
``proofs`` and the bound checks themselves.
"""
import statistics
import sys
import tempfile
import time
from pathlib import Path

# run from a checkout without installing: the repository root holds the packages
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import proofs  # noqa: E402
import reports  # noqa: E402
from formation_model import scenario, signals, simulate_scenario  # noqa: E402
from reports import registry  # noqa: E402


def timed(fn, repeat):
    fn()
    runs = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        runs.append(time.perf_counter() - t)
    return statistics.median(runs)


def main():
    sc = scenario.load("paper", overrides={"semantics": "sampled"})
    trace = simulate_scenario(sc)
    sig = signals(trace)
    derived = proofs.check(trace.params, trace.params["variants"], lemmas=False, feasibility=False).derived
    out = Path(tempfile.mkdtemp(prefix="bench_reports_"))
    print(f"paper, sampled, {trace.t[-1]:.0f} s: {trace.t.size} samples, {len(trace.agents)} followers, "
          f"{len(registry.BOUNDS)} bounds each")
    cases = [
        ("evaluate_trace(trace) (signals + derived + bounds)", 20, lambda: registry.evaluate_trace(trace)),
        ("  formation_model.signals(trace)", 20, lambda: signals(trace)),
        ("  proofs.check(..., lemmas=False, feasibility=False)", 50,
         lambda: proofs.check(trace.params, trace.params["variants"], lemmas=False, feasibility=False)),
        ("  evaluate_trace(trace, signals, derived) (bounds only)", 50,
         lambda: registry.evaluate_trace(trace, sig, derived)),
        ("build_report (no feasibility search, 8 figures)", 2,
         lambda: reports.build_report(sc, trace, out, feasibility=False)),
    ]
    width = max(len(name) for name, _, _ in cases)
    print(f"{'case'.ljust(width)}  {'median [ms]':>12}  runs")
    for name, repeat, fn in cases:
        print(f"{name.ljust(width)}  {1e3 * timed(fn, repeat):12.2f}  {repeat}")


if __name__ == "__main__":
    main()
