"""Campaign throughput: an ensemble of sampled ``paper`` runs with 1 and 2 workers, the
scheduling cost of one chunk, and a 10 000-point admissibility sweep.

Run with ``python benchmarks/bench_campaigns.py [--quick]``. The full size is
the issue's: 1000 sampled ``paper`` runs (60 s each, disturbance seed and
initial poses perturbed by +-0.1 m) per worker count; ``--quick`` runs 64.
Timings on a shared machine are noisy: say under what load they were taken.

Printed: runs per second in-process (``--workers 1``, no Dask) and on a
2-process LocalCluster (cluster start-up reported apart), the scaling ratio,
the Dask round trip of one task against the mean chunk time (the scheduling
share), and the sweep's margin time and whole-command time.
"""

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

# run from a checkout without installing: the repository root holds the packages
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from campaigns.ensemble import run_ensemble  # noqa: E402
from campaigns.sweep import run_sweep  # noqa: E402
from formation_model import scenario  # noqa: E402

PERTURB = ["seed", "poses=0.1"]
#: Trivial tasks submitted to measure Dask's per-task round trip.
PROBE_TASKS = 200


def _noop(x):
    return x


def task_round_trip(workers=2):
    """Median seconds per trivial task on a fresh LocalCluster, and its start-up time."""
    import logging

    from dask.distributed import Client, LocalCluster, wait

    t0 = time.perf_counter()
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    client = Client(cluster)
    startup = time.perf_counter() - t0
    try:
        wait(client.map(_noop, range(10), pure=False))  # warm-up
        per = []
        for _ in range(3):
            t = time.perf_counter()
            wait(client.map(_noop, range(PROBE_TASKS), pure=False))
            per.append((time.perf_counter() - t) / PROBE_TASKS)
        return statistics.median(per), startup
    finally:
        client.close()
        cluster.close()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="64 runs and a 50 x 50 sweep instead of 1000 and 100 x 100")
    ap.add_argument("--runs", type=int, default=None, help="ensemble size (overrides the two above)")
    args = ap.parse_args()
    runs = args.runs or (64 if args.quick else 1000)
    side = 50 if args.quick else 100
    base = scenario.load("paper", overrides={"semantics": "sampled"})
    rates = {}
    chunk_time = None
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            t = time.perf_counter()
            s = run_ensemble(base, runs=runs, out=Path(tmp) / f"w{workers}", perturb=PERTURB, workers=workers,
                             progress=False)
            wall = time.perf_counter() - t
            rates[workers] = (runs / wall, wall, s["chunk_size"])
            if workers == 1:
                chunk_time = wall / -(-runs // s["chunk_size"])
        t = time.perf_counter()
        sw = run_sweep(base, [f"K_f=0.5:10:{side}", f"rho_f=0.001:1:{side}"], out=Path(tmp) / "sweep",
                       progress=False)
        sweep_wall = time.perf_counter() - t
    per_task, startup = task_round_trip()
    print(f"ensemble: {runs} sampled paper runs (60 s each), perturbed by {', '.join(PERTURB)}")
    print(f"{'workers':>8}  {'runs/s':>8}  {'wall [s]':>9}  chunk")
    for w, (rate, wall, chunk) in rates.items():
        print(f"{w:>8}  {rate:8.2f}  {wall:9.1f}  {chunk}")
    print(f"scaling 2 vs 1 worker: {rates[2][0] / rates[1][0]:.2f}x (2-worker wall includes the cluster start-up)")
    print(f"LocalCluster(2) start-up: {startup:.2f} s; Dask round trip of one task: {1e3 * per_task:.2f} ms; "
          f"mean chunk {chunk_time:.2f} s -> scheduling share {100 * per_task / chunk_time:.3f} %")
    print(f"sweep {side} x {side} = {sw['points']} points: margins {1e3 * sw['margins_time_s']:.1f} ms, "
          f"whole command (grid.csv, heatmap, report) {sweep_wall:.2f} s")


if __name__ == "__main__":
    main()
