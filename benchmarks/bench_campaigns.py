"""Campaign speed against the targets of issue 19: one table, each row measured with a reference in the same run.

Run with ``python benchmarks/run.py bench_campaigns`` or
``python benchmarks/bench_campaigns.py [--quick] [--runs N] [--continuous-runs K]``.
Whole-process rows run the command line in a subprocess (imports, cluster
start-up and the campaign's outputs included); in-process rows time one
function. Timings on a shared machine are noisy: the load average at the
start and the end is printed with the table.

Rows (``what``, ``now``, ``reference`` measured in the same run, ``target``, ``met?``):

- ``formation ensemble paper --semantics sampled --runs N --workers 1``:
  runs/s of the whole process; reference: one chunk of 64 runs in-process,
  the engine alone, with the chunk reduction (:mod:`campaigns.monitor`; its
  ``formation_model.signals`` part apart) and with the trace-by-trace
  reduction (``campaigns.jobs.reduce_trace``), and
  the solution check of one run (``formation_model.verify_trace``) and of
  the runs a chunk picks at ``campaigns.jobs.CHECK_RATE`` together
  (``formation_model.verify_traces``, as a chunk checks them), with its share
  of a run of the chunk;
- the same with 2 local workers: ratio to one worker (target >= 1.8x);
- ``formation --help`` and ``formation check paper`` (whole process, best
  of 3; reference: ``check`` with an empty result cache);
- the campaign report (figures and HTML) of the N-run ensemble, in-process;
- a single sampled and a single continuous ``paper`` run (``formation
  simulate``, ``wall_time_s`` of its summary; reference: the whole process);
- a continuous ensemble of K perturbed runs on 2 workers, as minutes for 100;
- peak resident memory of the 1-worker ensemble process (one process does
  all the work there).
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# run from a checkout without installing: the repository root holds the packages
sys.path.insert(0, str(ROOT))

PERTURB = ["seed", "poses=0.1"]
#: The same as command-line options.
PERTURB_ARGS = [a for spec in PERTURB for a in ("--perturb", spec)]


def _cli(*args, env=None):
    """Wall time [s] of ``python -m formation ARGS`` and its peak RSS [MB] (children of this process)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "formation", *map(str, args)], cwd=ROOT, capture_output=True,
                         text=True, env={**os.environ, **(env or {})})
    wall = time.perf_counter() - t
    if res.returncode not in (0, 1):
        raise RuntimeError(f"formation {' '.join(map(str, args))}: exit {res.returncode}\n{res.stderr[-2000:]}")
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return wall, max(peak, before) / 1024.0


def _best(n, *args, env=None):
    return min(_cli(*args, env=env)[0] for _ in range(n))


def _chunk_reference(runs=64):
    """Runs/s of one in-process chunk: engine alone, + chunk reduction, + trace-by-trace reduction."""
    from campaigns import monitor
    from campaigns.ensemble import ensemble_spec
    from campaigns.jobs import CHECK_FACTOR, CHECK_RATE, SAMPLED_CHUNK_RUNS, reduce_trace, scenario_of_run
    from formation_model import scenario, signals, simulate_batch, verify_trace, verify_traces

    base = scenario.load("paper", overrides={"semantics": "sampled"})
    spec = ensemble_spec(base, semantics="sampled", perturb=PERTURB, seed=0)
    scs = [scenario_of_run(spec, k).scenario for k in range(runs)]
    simulate_batch(scs[:2], chunk_size=2)   # compiled kernels loaded
    t = time.perf_counter()
    traces = simulate_batch(scs, chunk_size=runs)
    engine = time.perf_counter() - t
    t = time.perf_counter()
    monitor.reduce_chunk(traces)
    chunk = time.perf_counter() - t
    t = time.perf_counter()
    for tr in traces:
        signals(tr)
    sig = time.perf_counter() - t
    t = time.perf_counter()
    for tr in traces:
        reduce_trace(tr)
    per_trace = time.perf_counter() - t
    t = time.perf_counter()
    verify_trace(traces[0], factor=CHECK_FACTOR)
    check = time.perf_counter() - t
    # a chunk checks its picked runs together (campaigns.jobs.check_rows): CHECK_RATE of a chunk of
    # SAMPLED_CHUNK_RUNS, at most the runs simulated here
    together = min(runs, max(1, round(SAMPLED_CHUNK_RUNS * CHECK_RATE["sampled"])))
    t = time.perf_counter()
    verify_traces(traces[:together], factor=CHECK_FACTOR)
    check_k = time.perf_counter() - t
    return {"engine": runs / engine, "monitor": runs / (engine + chunk), "reduce_trace": runs / (engine + per_trace),
            "reduce_ms": (1e3 * chunk / runs, 1e3 * per_trace / runs, 1e3 * sig / runs),
            "check": (check, check_k, together, 1e3 * check_k / SAMPLED_CHUNK_RUNS, SAMPLED_CHUNK_RUNS)}


def _report_time(folder):
    """Seconds to write the campaign report (figures and HTML) of an ensemble folder, from its store."""
    from campaigns.jobs import CampaignSpec, upgrade_rows
    from campaigns.execute import chunks_of
    from campaigns.report import write_ensemble_report
    from campaigns.store import Store

    summary = json.loads((folder / "summary.json").read_text())
    spec = CampaignSpec.from_dict(json.loads((folder / "campaign.json").read_text())["spec"])
    rows = upgrade_rows(Store(folder, spec).read(chunks_of(summary["runs"], spec.chunk_size)), spec.schema)
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        write_ensemble_report(out, summary, rows, spec.schema)
        return time.perf_counter() - t


def _simulate_wall(tmp, semantics):
    out = Path(tmp) / f"sim-{semantics}"
    whole, _ = _cli("simulate", "paper", "--semantics", semantics, "--out", out, "--force", "--no-progress")
    return json.loads((out / "summary.json").read_text())["wall_time_s"], whole


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="200 sampled and 4 continuous runs instead of 1000 and 8")
    ap.add_argument("--runs", type=int, default=None, help="sampled ensemble size")
    ap.add_argument("--continuous-runs", type=int, default=None, help="continuous ensemble size (2 workers)")
    args = ap.parse_args()
    runs = args.runs or (200 if args.quick else 1000)
    k_cont = args.continuous_runs or (4 if args.quick else 8)
    load0 = os.getloadavg()
    rows = []

    def row(what, now, ref, target, met):
        rows.append((what, now, ref, target, "yes" if met else "NO"))

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        ens = ("ensemble", "paper", "--semantics", "sampled", "--runs", runs, *PERTURB_ARGS, "--no-progress")
        w1, peak1 = _cli(*ens, "--workers", 1, "--out", tmp / "w1")
        ref = _chunk_reference()
        r1 = runs / w1
        row(f"ensemble sampled --runs {runs} --workers 1 (whole process)", f"{r1:.1f} runs/s ({w1:.0f} s)",
            f"chunk of 64 in-process: engine alone {ref['engine']:.1f}, + chunk reduction {ref['monitor']:.1f}, "
            f"+ reduce_trace {ref['reduce_trace']:.1f} runs/s (reduction {ref['reduce_ms'][0]:.1f} ms/run, "
            f"signals {ref['reduce_ms'][2]:.1f} of it, vs {ref['reduce_ms'][1]:.1f}); "
            f"solution check of one run {ref['check'][0]:.2f} s, of {ref['check'][2]} together "
            f"{ref['check'][1]:.2f} s ({ref['check'][3]:.0f} ms a run of a chunk of {ref['check'][4]})",
            ">= 40 runs/s", r1 >= 40)
        w2, _ = _cli(*ens, "--workers", 2, "--out", tmp / "w2")
        r2 = runs / w2
        row("same, 2 local workers", f"{r2:.1f} runs/s = {r2 / r1:.2f}x one worker", "1 worker above",
            ">= 1.8x", r2 / r1 >= 1.8)
        help_s = _best(3, "--help")
        cache = {"FORMATION_CACHE_DIR": str(tmp / "cache")}
        cold = _cli("check", "paper", env=cache)[0]
        check_s = _best(3, "check", "paper", env=cache)
        row("formation --help", f"{help_s:.2f} s", "-", "<= 1 s", help_s <= 1.0)
        row("formation check paper (results cached)", f"{check_s:.2f} s", f"empty cache {cold:.2f} s", "<= 2 s",
            check_s <= 2.0)
        rep = _report_time(tmp / "w1")
        row(f"campaign report of the {runs} runs (figures, HTML)", f"{rep:.2f} s", "-", "<= 3 s", rep <= 3.0)
        s_wall, s_whole = _simulate_wall(tmp, "sampled")
        row("single sampled run (simulate, wall_time_s)", f"{s_wall:.2f} s", f"whole process {s_whole:.1f} s",
            "<= 0.3 s", s_wall <= 0.3)
        c_wall, c_whole = _simulate_wall(tmp, "continuous")
        row("single continuous run (simulate, wall_time_s) [lead]", f"{c_wall:.2f} s",
            f"whole process {c_whole:.1f} s", "<= 2 s", c_wall <= 2.0)
        wc, _ = _cli("ensemble", "paper", "--semantics", "continuous", "--runs", k_cont, *PERTURB_ARGS,
                     "--workers", 2, "--no-progress", "--out", tmp / "cont")
        per100 = wc / k_cont * 100 / 60
        row(f"continuous ensemble, 2 workers [lead] ({k_cont} runs measured)", f"{per100:.1f} min per 100 runs",
            f"{wc:.0f} s for {k_cont}", "<= 2 min", per100 <= 2.0)
        row(f"peak memory, 1-worker ensemble of {runs} runs", f"{peak1:.0f} MB", "-", "<= 1 GB", peak1 <= 1024)
    load1 = os.getloadavg()
    header = ("what", "now", "reference (same run)", "target", "met?")
    widths = [max(len(str(r[c])) for r in [header, *rows]) for c in range(5)]
    print(f"load average at start {load0[0]:.2f}, at end {load1[0]:.2f} (2 cores: above 2 the timings are shared)")
    print("| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print("| " + " | ".join(str(v).ljust(w) for v, w in zip(r, widths)) + " |")


if __name__ == "__main__":
    main()
