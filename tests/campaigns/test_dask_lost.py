"""Issue 17 (13-14): a scheduler lost mid-campaign, or every worker gone, is one line; finished chunks stay.

A real ``dask scheduler`` and ``dask worker`` on 127.0.0.1 (a free port),
started and killed by the test; every wait is a poll with a deadline.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from campaigns.execute import NO_WORKERS_TIMEOUT_S

ROOT = Path(__file__).resolve().parents[2]
#: Deadline of each wait [s]: scheduler start, first stored chunk, the command's end (a loaded machine).
DEADLINE_S = 120


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(predicate, what, proc=None):
    end = time.monotonic() + DEADLINE_S
    while not predicate():
        assert time.monotonic() < end, f"no {what} within {DEADLINE_S} s"
        if proc is not None:
            assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)


def _dask(*args):
    exe = Path(sys.executable).with_name("dask")
    if not exe.exists():
        pytest.skip("the dask command of dask[distributed] is not installed beside this Python")
    return subprocess.Popen([str(exe), *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def _chunks(out):
    store = out / "store"
    return [f for f in os.listdir(store) if f.startswith("chunk")] if store.is_dir() else []


@pytest.fixture
def cluster():
    port = _free_port()
    scheduler = _dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")
    address = f"tcp://127.0.0.1:{port}"
    _wait(lambda: socket.socket().connect_ex(("127.0.0.1", port)) == 0, "scheduler", scheduler)
    worker = _dask("worker", address, "--nthreads", "1", "--no-dashboard")
    yield address, scheduler, worker
    for p in (worker, scheduler):
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)


def _campaign(address, out):
    # many chunks of short runs: the first is stored long before the last
    return subprocess.Popen([sys.executable, "-m", "formation", "ensemble", "paper", "--semantics", "sampled",
                             "--duration", "3", "--runs", "4096", "--scheduler", address, "--out", str(out)],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.mark.parametrize("kill", ["scheduler", "worker"])
def test_lost_scheduler_or_workers_is_one_line_and_keeps_finished_chunks(cluster, tmp_path, kill):
    address, scheduler, worker = cluster
    out = tmp_path / "ens"
    proc = _campaign(address, out)
    _wait(lambda: _chunks(out), "stored chunk", proc)
    os.killpg((scheduler if kill == "scheduler" else worker).pid, signal.SIGKILL)
    _, err = proc.communicate(timeout=DEADLINE_S + NO_WORKERS_TIMEOUT_S)
    lines = err.strip().splitlines()
    assert proc.returncode == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    want = "the scheduler was lost" if kill == "scheduler" else f"no worker left for {NO_WORKERS_TIMEOUT_S} s"
    assert want in lines[0] and "run the same command again to resume" in lines[0]
    assert _chunks(out)          # what finished is kept
