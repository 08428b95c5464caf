"""Subset simulation (campaigns.rare): known answers, then short ``paper`` runs against plain Monte Carlo."""

import csv
import json
import math

import numpy as np
import pytest
from scipy.stats import beta as beta_dist, norm

from campaigns import stats
from campaigns.rare import (MissingLibrary, limit_state_space, run_rare, subset_probability,
                            uniform_distribution)
from campaigns.space import SpaceError
from formation_model import scenario

ot = pytest.importorskip("openturns")

#: Short runs: the closest approach of followers 0 and 1 within 2 s is a smooth function of
#: their initial positions (~30 runs/s in one process).
DURATION = 2.0
#: Initial positions uniform in +-0.1 m (6 coordinates).
PERTURB = ("poses=0.1",)


def _linear(beta, d):
    # g(u) = beta - sum(u)/sqrt(d) over standard normals: g ~ N(beta, 1), P(g < 0) = Phi(-beta).
    return lambda X, U: (beta - X.sum(axis=1) / math.sqrt(d), None)


def test_linear_limit_state_at_1e_minus_6_within_its_stated_interval():
    d, p = 4, 1e-6
    f = _linear(norm.isf(p), d)
    results = [subset_probability(f, ot.Normal(d), 0.0, samples=1000, seed=s) for s in range(30)]
    inside = sum(r.interval[0] <= p <= r.interval[1] for r in results)
    estimates = np.array([r.probability for r in results])
    # A 95 % interval: 30 independent seeds leave at most a few outside (P(>= 5 outside) < 1 %).
    assert inside >= 26, inside
    # Unbiased: the mean of 30 estimates (each cv ~ 0.4) within 25 % (> 3 standard errors).
    assert abs(estimates.mean() / p - 1) < 0.25, estimates.mean()
    # Au-Beck's cost: N per level, 6 levels for 1e-6 at p0 = 0.1, far below plain MC's 1e6/cv^2.
    assert all(r.reached and r.simulations == 1000 * len(r.levels) <= 7000 for r in results)
    assert all(r.levels[-1] == 0.0 and all(a > b for a, b in zip(r.levels, r.levels[1:])) for r in results)


def test_uniform_inputs_through_the_iso_probabilistic_transform():
    # X1 + X2 over two uniforms on [0, 1]: P(X1 + X2 < c) = c^2 / 2 for c <= 1 (Irwin-Hall).
    p = 1e-4
    c = math.sqrt(2 * p)
    dist = uniform_distribution([[0.0, 1.0], [0.0, 1.0]])
    seen = []

    def g(X, U):
        seen.append(X)
        return X.sum(axis=1) - c, None
    results = [subset_probability(g, dist, 0.0, samples=500, seed=s) for s in range(10)]
    X = np.concatenate(seen)
    assert X.min() >= 0.0 and X.max() <= 1.0
    est = np.array([r.probability for r in results])
    assert sum(r.interval[0] <= p <= r.interval[1] for r in results) >= 8
    assert abs(est.mean() / p - 1) < 0.3, est.mean()
    # The most likely failing points are failing points of the space.
    for r in results:
        assert r.failing and all(sum(f["point"]) < c for f in r.failing)


def test_same_seed_same_points():
    f = _linear(3.0, 3)
    a = subset_probability(f, ot.Normal(3), 0.0, samples=200, seed=5)
    b = subset_probability(f, ot.Normal(3), 0.0, samples=200, seed=5)
    c = subset_probability(f, ot.Normal(3), 0.0, samples=200, seed=6)
    assert a.to_dict() == b.to_dict()
    assert a.probability != c.probability


def test_level_never_reached_stops_with_a_bound():
    # g >= 1 everywhere: no population goes below 0; the first population of N runs bounds P.
    r = subset_probability(lambda X, U: (np.maximum(X[:, 0], 0) + 1, None), ot.Normal(3), 0.0, samples=100, seed=0)
    assert not r.reached
    assert r.bound == pytest.approx(stats.clopper_pearson(0, 100, 0.95)[1])
    # Always descending, never reaching: stops after max_levels with P(g < gamma_{k-1}) x CP bound.
    r = subset_probability(lambda X, U: (X[:, 0] + 100, None), ot.Normal(3), 0.0, samples=100, seed=0,
                           max_levels=4)
    assert not r.reached and len(r.levels) <= 5
    assert 0 < r.bound < r.level_probabilities[-2]


def _base():
    return scenario.load("paper", overrides={"duration": DURATION, "semantics": "sampled"})


def test_agrees_with_a_plain_ensemble_near_1e_minus_2(tmp_path):
    from campaigns.ensemble import run_ensemble

    base = _base()
    level = 1.04  # [m]: about 2 % of the runs bring followers 0 and 1 closer than this within 2 s
    run_ensemble(base, runs=300, perturb=PERTURB, workers=1, out=tmp_path / "ens", progress=False,
                 check_rate=0.0)
    with open(tmp_path / "ens" / "runs.csv", newline="") as fh:
        margins = [float(r["min_separation_0_margin"]) for r in csv.DictReader(fh)]
    k = sum(m < level for m in margins)
    lo, hi = stats.clopper_pearson(k, len(margins), 0.95)
    summary = run_rare(base, out=tmp_path / "rare", runs=100, level=level, bound="min_separation:0",
                       perturb=PERTURB, workers=1, progress=False, check_rate=0.0, seed=1)
    r = summary["rare"]
    assert 1 <= k and r["reached"]
    assert lo <= r["probability"] <= hi, (k, lo, hi, r["probability"])
    assert r["interval"][0] <= hi and lo <= r["interval"][1]
    assert r["simulations"] == 100 * len(r["levels"])


def test_resumes_from_its_store_and_failing_runs_replay(tmp_path):
    from campaigns.export import export_run
    from formation_model import simulate_scenario
    from reports import registry

    base = _base()
    kw = dict(out=tmp_path / "r", runs=20, level=1.1, bound="min_separation:0", perturb=PERTURB, workers=1,
              progress=False, check_rate=0.0, seed=3)
    first = run_rare(base, **kw)
    again = run_rare(base, **kw)
    assert first["runs_computed"] == first["rare"]["simulations"] > 0
    assert again["runs_computed"] == 0 and again["rare"] == first["rare"]
    f = first["rare"]["failing"][0]
    path = export_run(tmp_path / "r", f["run"], tmp_path / "f.toml")
    trace = simulate_scenario(scenario.load(path), semantics="sampled")
    assert registry.robustness(registry.evaluate_trace(trace), "min_separation", 0) == f["robustness"] < 1.1
    doc = json.loads((tmp_path / "r" / "campaign.json").read_text())
    assert doc["kind"] == "rare" and (tmp_path / "r" / "report.md").is_file()


def test_plain_monte_carlo_cheaper_is_said(tmp_path):
    # The median of the margin: P ~ 0.5, reached by the first population.
    s = run_rare(_base(), out=tmp_path / "r", runs=20, level=1.19, bound="min_separation:0", perturb=PERTURB,
                 workers=1, progress=False, check_rate=0.0)
    assert s["rare"]["reached"] and len(s["rare"]["levels"]) == 1
    assert any("not rare: plain Monte Carlo" in m for m in s["messages"])


def test_unreached_level_on_paper_is_said(tmp_path):
    # A distance is never below -1 m.
    s = run_rare(_base(), out=tmp_path / "r", runs=20, level=-1.0, bound="min_separation:0", perturb=PERTURB,
                 workers=1, progress=False, check_rate=0.0, max_levels=2)
    assert not s["rare"]["reached"] and s["rare"]["bound"] > 0
    assert any("not reached" in m for m in s["messages"])
    assert s["rare"]["simulations"] <= 60


@pytest.mark.parametrize("perturb, rule", [(("seed", "poses=0.1"), "disturbance=K"), ((), "no coordinate"),
                                           (("K_f=5:5",), "zero width")])
def test_space_must_make_the_robustness_a_function_of_the_point(perturb, rule):
    with pytest.raises(SpaceError, match=rule) as exc:
        limit_state_space(perturb, _base())
    assert str(exc.value).startswith("--perturb")


@pytest.mark.parametrize("runs", [15, 10, 0])
def test_runs_must_give_whole_chains(tmp_path, runs):
    with pytest.raises(SpaceError, match="--runs"):
        run_rare(_base(), out=tmp_path / "r", runs=runs, bound="min_separation:0", perturb=PERTURB, workers=1)
    assert not (tmp_path / "r").exists()


def test_missing_openturns_names_the_extra(tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "openturns", None)
    with pytest.raises(MissingLibrary, match=r"formation-hybrid\[rare\]"):
        run_rare(_base(), out=tmp_path / "r", runs=20, bound="min_separation:0", perturb=PERTURB)


def test_clopper_pearson_is_the_beta_quantile():
    # The bound of an unreached level: the exact upper end, independent of scipy's binomtest.
    assert stats.clopper_pearson(0, 100, 0.95)[1] == pytest.approx(beta_dist.ppf(0.975, 1, 100))


@pytest.fixture
def scheduler_on_localhost():
    """A ``dask scheduler`` and one ``dask worker`` on 127.0.0.1 (a free port), killed afterwards."""
    import os
    import signal
    import socket
    import subprocess
    import sys
    import time
    from pathlib import Path

    exe = Path(sys.executable).with_name("dask")
    if not exe.exists():
        pytest.skip("the dask command of dask[distributed] is not installed beside this Python")
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]

    def start(*args):
        return subprocess.Popen([str(exe), *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
    procs = [start("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")]
    end = time.monotonic() + 120
    while socket.socket().connect_ex(("127.0.0.1", port)) != 0:
        assert time.monotonic() < end and procs[0].poll() is None, "no scheduler within 120 s"
        time.sleep(0.2)
    address = f"tcp://127.0.0.1:{port}"
    procs.append(start("worker", address, "--nthreads", "1", "--no-dashboard"))
    yield address
    for p in reversed(procs):
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
        p.wait(timeout=30)


def test_on_a_dask_scheduler_the_same_estimate_as_in_process(tmp_path, scheduler_on_localhost):
    kw = dict(runs=20, level=1.1, bound="min_separation:0", perturb=PERTURB, progress=False, check_rate=0.0,
              seed=4)
    here = run_rare(_base(), out=tmp_path / "here", workers=1, **kw)
    there = run_rare(_base(), out=tmp_path / "there", scheduler=scheduler_on_localhost, **kw)
    assert there["runs_computed"] == there["rare"]["simulations"] > 0
    assert there["rare"] == here["rare"]
