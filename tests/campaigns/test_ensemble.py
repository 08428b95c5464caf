"""Ensembles: the output contract, determinism across executors, resume, export, refusals.

Short sampled runs (2 s of the paper scenario) keep this fast; the numbers
compared are the campaign's own rows recomputed another way (another
executor, an interrupted and resumed process, a replay of the exported
scenario), and fractions recounted from runs.csv.
"""

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from campaigns.ensemble import csv_value, ensemble_spec, run_ensemble
from campaigns.execute import SchedulerError
from campaigns.export import export_run
from campaigns.jobs import reduce_trace
from campaigns.space import SpaceError
from campaigns.store import StoreError
from formation_model import scenario, simulate_scenario

ROOT = Path(__file__).resolve().parents[2]
DURATION = 2.0
PERTURB = ["seed", "poses=0.1", "headings=0.1"]
#: Runs per chunk of the reference ensemble, given explicitly (the default,
#: campaigns.jobs.chunk_size_for, holds every run of these short runs in one chunk).
CHUNK = 32
#: Runs of the reference ensemble: two chunks (32 + 8 runs).
RUNS = 40
#: Bound on waiting for subprocesses (a loaded 2-core machine).
WAIT_S = 120


def _env():
    return {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}


def _base():
    return scenario.load("paper", overrides={"duration": DURATION, "semantics": "sampled"})


def _rows(out):
    with open(Path(out) / "runs.csv") as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        r.pop("wall_time_s")  # the one column that is not reproducible
    return rows


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ens"
    summary = run_ensemble(_base(), runs=RUNS, out=out, perturb=PERTURB, seed=7, workers=1, progress=False,
                           chunk_size=CHUNK)
    return out, summary


def test_contract_and_fractions_recounted_from_runs_csv(reference):
    out, summary = reference
    for key in ("runs", "confidence", "verdicts", "stopping", "hoeffding_runs", "wall_time_s", "runs_per_s",
                "provenance"):
        assert key in summary
    assert summary["runs"] == RUNS and summary["hoeffding_runs"] == 738
    assert summary["chunk_size"] == CHUNK < RUNS  # more than one job
    assert json.loads((out / "summary.json").read_text())["runs"] == RUNS
    assert {p.name for p in out.iterdir()} >= {"campaign.json", "runs.csv", "summary.json", "report.html",
                                                "report.md", "figures", "store"}
    rows = _rows(out)
    assert [int(r["run"]) for r in rows] == list(range(RUNS))
    header = list(rows[0])
    assert header[:2] == ["run", "seed"] and "dx_0" in header and "dtheta_2" in header
    assert header.index("status") > header.index("dtheta_2")
    assert header[header.index("status") + 1] == "solution_ok"
    assert header[-1] == "min_separation"
    assert summary["solution_failed"] == [] and summary["runs_counted"] == RUNS
    for v in summary["verdicts"]:
        assert set(v) >= {"id", "robot", "holds", "applicable", "runs", "fraction", "ci"}
        assert v["runs"] == RUNS
        if v["robot"] is None:
            assert v["applicable"] == RUNS
            continue
        i = int(v["robot"].split("[")[1].rstrip("]"))
        if v["id"] == "zeno_none":
            k, n = sum(r[f"zeno_{i}"] == "none" for r in rows), RUNS
        elif v["id"] == "final_following":
            k, n = sum(r[f"final_mode_{i}"] == "following" for r in rows), RUNS
        else:
            k = sum(r[f"{v['id']}_{i}_holds"] == "true" for r in rows)
            n = sum(r[f"{v['id']}_{i}_applied"] == "true" for r in rows)
        assert (v["holds"], v["applicable"]) == (k, n)
        if n == 0:
            assert v["fraction"] is None and v["ci"] is None and v["evaluable"] is False
        else:
            assert v["fraction"] == k / n and v["ci"][0] <= v["fraction"] <= v["ci"][1]
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(list((out / "figures").glob("*.png")))
    assert html.index("verdict_matrix") < html.index("<table")


def test_a_row_depends_only_on_its_index_and_the_spec(reference, tmp_path):
    out, _ = reference
    # 5 runs: one chunk [0, 5) instead of [0, 32): same rows for the same indices.
    short = tmp_path / "short"
    run_ensemble(_base(), runs=5, out=short, perturb=PERTURB, seed=7, workers=1, progress=False,
                 chunk_size=CHUNK)
    assert _rows(short) == _rows(out)[:5]
    # The default chunk size: all 40 runs in one batch instead of 32 + 8, the same rows.
    default = tmp_path / "default"
    s = run_ensemble(_base(), runs=RUNS, out=default, perturb=PERTURB, seed=7, workers=1, progress=False)
    assert s["chunk_size"] > RUNS and _rows(default) == _rows(out)
    other = tmp_path / "other_seed"
    run_ensemble(_base(), runs=2, out=other, perturb=PERTURB, seed=8, workers=1, progress=False)
    assert _rows(other) != _rows(out)[:2]


def test_same_rows_with_two_local_workers(reference, tmp_path):
    out, _ = reference
    two = tmp_path / "two"
    run_ensemble(_base(), runs=RUNS, out=two, perturb=PERTURB, seed=7, workers=2, progress=False,
                 chunk_size=CHUNK)
    assert _rows(two) == _rows(out)


def test_a_store_of_another_chunk_size_is_resumed_in_its_chunks(reference, tmp_path):
    """A store written with another chunk size (an older default) is resumed, not refused."""
    out, _ = reference
    resumed = tmp_path / "resumed"
    shutil.copytree(out, resumed)
    assert ensemble_spec(_base(), perturb=PERTURB, seed=7).chunk_size != CHUNK
    s = run_ensemble(_base(), runs=RUNS, out=resumed, perturb=PERTURB, seed=7, workers=1, progress=False)
    assert s["chunk_size"] == CHUNK and s["runs_computed"] == 0
    assert _rows(resumed) == _rows(out)
    # An explicit chunk size is the caller's spec: another store key, refused without --force.
    with pytest.raises(StoreError, match="another campaign spec"):
        run_ensemble(_base(), runs=RUNS, out=resumed, perturb=PERTURB, seed=7, workers=1, progress=False,
                     chunk_size=2 * CHUNK)


def test_same_rows_on_a_real_scheduler_with_a_worker_killed(reference, tmp_path):
    out, _ = reference
    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                               "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)],
                              cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.time() + WAIT_S
        while not sched_file.exists() and time.time() < deadline:
            time.sleep(0.2)
        assert sched_file.exists(), "dask scheduler did not start"
        time.sleep(0.5)  # the file is written before it is complete on a loaded machine
        address = json.loads(sched_file.read_text())["address"]
        # Two workers without nannies: killing one kills its process for good.
        workers = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--no-nanny",
                                     "--nthreads", "1", "--no-dashboard"],
                                    cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                   for _ in range(2)]
        procs += workers
        cluster = tmp_path / "cluster"
        result = {}
        campaign = threading.Thread(target=lambda: result.setdefault("summary", run_ensemble(
            _base(), runs=RUNS, out=cluster, perturb=PERTURB, seed=7, scheduler=address, progress=False,
            chunk_size=CHUNK)))
        campaign.start()
        # As soon as the first chunk is stored, kill a worker: the other chunk is in flight
        # on one of them; whatever it held is rerun by the scheduler on the survivor.
        while not list((cluster / "store").glob("chunk-*.json")) and campaign.is_alive():
            time.sleep(0.02)
        workers[0].kill()
        campaign.join(WAIT_S)
        assert not campaign.is_alive() and "summary" in result
        rows = _rows(cluster)
        assert [int(r["run"]) for r in rows] == list(range(RUNS))  # nothing lost, nothing twice
        assert rows == _rows(out)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()


def test_export_replays_a_run_bit_for_bit(reference, tmp_path):
    out, _ = reference
    k = 4
    path = export_run(out, k, tmp_path / "run4.toml")
    sc = scenario.load(path)
    row = reduce_trace(simulate_scenario(sc))
    stored = _rows(out)[k]
    for key, value in row.items():
        assert csv_value(value) == stored[key], key
    with pytest.raises(StoreError):
        export_run(out, 99, tmp_path / "x.toml")


#: Runs of the interrupted command line campaign: two chunks of the default size.
CLI_RUNS = ensemble_spec(_base(), seed=3).chunk_size + 16


def _cli(out, runs=CLI_RUNS):
    return [sys.executable, "-m", "formation", "ensemble", "paper", "--duration", str(DURATION), "--semantics",
            "sampled", "--runs", str(runs), "--seed", "3", "--workers", "1", "--no-progress", "--out", str(out)]


def _wait_chunks(store, n, proc):
    deadline = time.time() + WAIT_S
    while len(list(store.glob("chunk-*.json"))) < n and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)


def test_interrupt_then_kill_then_resume_equals_uninterrupted(tmp_path):
    out = tmp_path / "resumed"
    store = out / "store"
    # Ctrl-C after the first chunk: one line, exit 130, the store kept.
    proc = subprocess.Popen(_cli(out), cwd=ROOT, env=_env(), stderr=subprocess.PIPE, text=True)
    _wait_chunks(store, 1, proc)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=WAIT_S)
    assert proc.returncode == 130
    assert "interrupted" in err and len(err.strip().splitlines()) == 1
    kept = len(list(store.glob("chunk-*.json")))
    assert kept >= 1
    # kill -9 after one more chunk: no cleanup at all.
    proc = subprocess.Popen(_cli(out), cwd=ROOT, env=_env(), stderr=subprocess.DEVNULL)
    _wait_chunks(store, kept + 1, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=WAIT_S)
    assert not list(store.glob("*.tmp*"))
    done = subprocess.run(_cli(out), cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=WAIT_S)
    assert done.returncode == 0, done.stderr
    fresh = tmp_path / "fresh"
    run_ensemble(_base(), runs=CLI_RUNS, out=fresh, perturb=[], seed=3, workers=1, progress=False)
    assert _rows(out) == _rows(fresh)
    # Another spec into the same folder: refused (exit 2) unless --force.
    other = _cli(out)
    other[other.index("--seed") + 1] = "4"
    refused = subprocess.run(other, cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=WAIT_S)
    assert refused.returncode == 2 and "another campaign spec" in refused.stderr


def test_bad_input_refused_before_work(tmp_path):
    base = _base()
    with pytest.raises(SpaceError, match="--runs"):
        run_ensemble(base, runs=0, out=tmp_path / "a", workers=1, progress=False)
    with pytest.raises(SpaceError, match="unknown perturbation"):
        run_ensemble(base, runs=2, out=tmp_path / "b", perturb=["speed=1:2"], workers=1, progress=False)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    t0 = time.time()
    with pytest.raises(SchedulerError, match="no Dask scheduler"):
        run_ensemble(base, runs=2, out=tmp_path / "c", scheduler="tcp://127.0.0.1:9", progress=False)
    assert time.time() - t0 < 30  # a connect timeout, not a hang


@pytest.mark.parametrize("chunk_size", [None, CHUNK])
def test_sequential_stop_at_the_first_look_with_bonferroni_confidence(tmp_path, chunk_size):
    from scipy.stats import binom

    # Looks at 32 and 64 runs (campaigns.stats.look_schedule): each at 1 - 0.05/2.
    # At 32 runs every exact interval at 97.5 % is narrower than 2H = 0.8
    # (the widest, k = 16, is about 0.4), so the campaign stops there.
    # The looks are the same whatever the chunk size: with the default one the
    # 64 runs are one chunk, and the look at 32 counts its first 32.
    s = run_ensemble(_base(), runs=64, out=tmp_path / "seq", half_width=0.4, workers=1, progress=False,
                     chunk_size=chunk_size)
    assert s["runs"] == 32 and s["stopping"]["stopped_early"] is True
    assert s["stopping"]["looks"] == [32, 64]
    assert s["runs_computed"] == min(64, s["chunk_size"])
    assert s["interval_confidence"] == pytest.approx(1 - 0.05 / 2)
    for v in s["verdicts"]:
        if not v["evaluable"]:  # applied in none of the 32 runs: no interval, not waited for
            assert v["ci"] is None and [v["id"], v["robot"]] in s["stopping"]["not_evaluable"]
            continue
        lo, hi = v["ci"]
        k, n = v["holds"], v["applicable"]
        # Exact tails at alpha/2 = 0.0125 each (hi = 1 when k = n, lo = 0 when k = 0).
        if k < n:
            assert binom.cdf(k, n, hi) == pytest.approx(0.0125, rel=1e-5)
        if k > 0:
            assert binom.sf(k - 1, n, lo) == pytest.approx(0.0125, rel=1e-5)
        assert hi - lo <= 0.8
    assert len(_rows(tmp_path / "seq")) == 32


def test_export_command_line(reference, tmp_path):
    from formation.cli import main

    out, _ = reference
    assert main(["export", str(out), "--run", "2", "--out", str(tmp_path / "r2.toml")]) == 0
    assert scenario.load(tmp_path / "r2.toml").seed == int(_rows(out)[2]["seed"])
    assert main(["export", str(out), "--run", "99", "--out", str(tmp_path / "r99.toml")]) == 2
    assert main(["export", str(tmp_path), "--run", "0", "--out", str(tmp_path / "r0.toml")]) == 2


def test_runs_csv_says_where_each_bound_applied(tmp_path):
    """A small real ensemble through the command line: BOUND_i_applied beside _holds and _margin."""
    from formation.cli import main
    from reports import registry

    out = tmp_path / "small"
    assert main(["ensemble", "paper", "--semantics", "sampled", "--runs", "4", "--duration", "5",
                 "--workers", "1", "--no-progress", "--out", str(out)]) == 0
    rows = _rows(out)
    header = list(rows[0])
    summary = json.loads((out / "summary.json").read_text())
    verdicts = {(v["id"], v["robot"]): v for v in summary["verdicts"]}
    n_followers = 3
    for b in registry.BOUNDS:
        for i in range(n_followers):
            k = header.index(f"{b.id}_{i}_applied")
            assert header[k + 1:k + 3] == [f"{b.id}_{i}_holds", f"{b.id}_{i}_margin"]
            applied = [r[f"{b.id}_{i}_applied"] for r in rows]
            assert set(applied) <= {"true", "false"}
            # Applied exactly where holds is decided (true/false); empty where it never applied.
            assert [a == "true" for a in applied] == [r[f"{b.id}_{i}_holds"] != "" for r in rows]
            v = verdicts[(b.id, f"follower[{i}]")]
            assert v["applicable"] == applied.count("true") and v["runs"] == 4
    # 5 s of the paper scenario: nobody reaches following, so eq. 11 is not evaluable, and said so.
    assert verdicts[("eq11_eps_f_envelope", "follower[0]")]["fraction"] is None
    assert "n/e (0 of 4)" in (out / "report.md").read_text()
    assert all(r["solution_ok"] == "" for r in rows)  # not checked yet


def test_runs_whose_solution_failed_are_listed_apart(tmp_path, monkeypatch):
    """Rows marked solution_ok false (by hand, in the stored rows) are left out and listed."""
    from campaigns.store import Store

    read = Store.read

    def marked(self, chunks):
        rows = read(self, chunks)
        for r in rows:
            r["solution_ok"] = r["run"] not in (1, 3)
        return rows

    monkeypatch.setattr(Store, "read", marked)
    out = tmp_path / "failed"
    s = run_ensemble(_base(), runs=5, out=out, workers=1, progress=False)
    assert s["solution_failed"] == [1, 3] and s["solution_failed_count"] == 2
    assert s["runs"] == 5 and s["runs_counted"] == 3
    assert all(v["runs"] == 3 for v in s["verdicts"])
    assert [r["solution_ok"] for r in _rows(out)] == ["true", "false", "true", "false", "true"]
    assert "runs 1, 3" in (out / "report.md").read_text()
