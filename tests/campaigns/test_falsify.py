"""Falsification end to end on short ``paper`` runs (a few seconds of simulated time)."""

import json

import numpy as np
import pytest

from campaigns.falsify import FalsifyError, FalsifySpec, Problem, history_csv, run_falsification
from campaigns.stl import SpecError
from campaigns.store import Store
from formation.cli import main
from formation_model import scenario, simulate_scenario

DURATION = 3.0  # s: enough for several switches of the supervisor, ~0.1 s per run


def _spec(**kw):
    sc = scenario.load("paper", overrides={"duration": DURATION, "semantics": "sampled"})
    args = dict(scenario=scenario.to_raw(sc), semantics="sampled", over=("poses=0.2",), bound=None,
                spec=None, optimizer="random", budget=4, trials=2, seed=7)
    args.update(kw)
    return FalsifySpec(**args)


def test_requirement_that_cannot_fail_is_never_falsified():
    # A distance is >= 0, so clearance_0 >= -1 has robustness >= 1 on every run.
    res = run_falsification(_spec(spec="always(clearance_0 >= -1)", budget=5, trials=2))
    assert not res.falsified
    assert all(tr["simulations"] == 5 and not tr["falsified"] for tr in res.trials)
    assert min(tr["best_robustness"] for tr in res.trials) >= 1.0


def test_random_search_same_seed_same_history():
    spec = _spec(spec="always[0:2](z1_0 <= 2.5)", budget=4, trials=2)
    a, b = history_csv(run_falsification(spec)), history_csv(run_falsification(spec))
    assert a == b and len(a.splitlines()) > 1
    other = history_csv(run_falsification(_spec(spec="always[0:2](z1_0 <= 2.5)", budget=4, trials=2, seed=8)))
    assert other != a


def test_points_are_the_simulated_scenarios():
    # The robustness recorded for a point is that of the scenario the point
    # describes: simulate it independently and monitor z1 by hand.
    spec = _spec(spec="always(z1_0 <= 10)", budget=2, trials=1)
    res = run_falsification(spec)
    h = res.trials[0]["history"][1]
    base = scenario.from_dict(spec.scenario)
    robots = np.array(base.robots, float)
    robots[:, 0] += h["point"][:3]     # dx_0..dx_2 then dy_0..dy_2
    robots[:, 1] += h["point"][3:]
    sc = scenario.with_overrides(base, {"robots": robots.tolist()})
    from formation_model import signals
    z1 = signals(simulate_scenario(sc, semantics="sampled"))["z1"][:, 0]
    assert h["robustness"] == pytest.approx(10 - z1.max(), abs=1e-12)


def test_stops_at_first_falsifying_run():
    # z1_0 <= 0 is violated by every run (follower 0 starts away from the leader).
    res = run_falsification(_spec(spec="always(z1_0 <= 0)", budget=10, trials=2))
    assert res.falsified
    assert [tr["simulations"] for tr in res.trials] == [1, 1]
    assert all(tr["history"][0]["robustness"] < 0 for tr in res.trials)


def test_resume_recomputes_only_missing_trials(tmp_path):
    spec = _spec(spec="always(clearance_1 >= 0.2)", budget=3, trials=3)
    store = Store(tmp_path / "st", spec)
    first = run_falsification(spec, store)
    assert first.computed == 3
    (tmp_path / "st" / "store" / "chunk-00000001-00000002.json").unlink()
    again = run_falsification(spec, Store(tmp_path / "st", spec))
    assert again.computed == 1
    assert history_csv(again) == history_csv(first)


@pytest.mark.parametrize("kw, match", [
    (dict(spec="always(z1_0 <= "), "Syntax"),
    (dict(spec="always(speed_0 <= 1)"), "unknown signal 'speed_0'"),
])
def test_bad_formula_refused_before_any_run(kw, match):
    with pytest.raises(SpecError, match=match) as info:
        Problem(_spec(**kw))
    assert "clearance_0" in str(info.value) and "mode_2" in str(info.value)


@pytest.mark.parametrize("kw, match", [
    (dict(bound="no_such_bound"), "unknown bound id; known: .*min_separation"),
    (dict(bound="min_separation:3"), "FOLLOWER must be an integer 0..2"),
    (dict(spec="always(t >= 0)", budget=0), "--budget"),
    (dict(spec="always(t >= 0)", over=()), "no coordinate"),
])
def test_bad_requests_refused(kw, match):
    with pytest.raises(FalsifyError, match=match):
        Problem(_spec(**kw))


def test_cli_refuses_unknown_signal_with_list_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "f"
    rc = main(["falsify", "paper", "--set", f"duration={DURATION}", "--spec", "always(foo >= 0)",
               "--over", "poses=0.1", "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "unknown signal 'foo'" in err and "clearance_0" in err
    assert not out.exists()


def test_cli_falsifying_toml_replays_with_same_robustness(tmp_path):
    # eq. 17 is violated by the paper run from its first samples (the
    # report's earliest violation); the falsifying run, reported again by
    # `formation report`, must show that violation with the same margin.
    out = tmp_path / "f"
    rc = main(["falsify", "paper", "--set", f"duration={DURATION}", "--semantics", "sampled",
               "--bound", "eq17_z1_envelope", "--over", "headings=0.3", "--optimizer", "random",
               "--budget", "6", "--trials", "1", "--workers", "1", "--no-progress", "--out", str(out)])
    doc = json.loads((out / "falsification.json").read_text())
    assert rc == 1 and doc["falsified"] and doc["trials"][0]["simulations"] == 1
    assert doc["replay_robustness"] == doc["best_robustness"]
    for name in ("history.csv", "validation.csv", "falsifying.toml", "report.md", "figures/robustness.png"):
        assert (out / name).is_file(), name
    assert (out / "validation.csv").read_text().splitlines()[0] == \
        "system,property,simulations,time,falsified,input"
    rep = tmp_path / "r"
    assert main(["report", str(out / "falsifying.toml"), "--ensemble", "0", "--no-progress", "--out", str(rep)]) == 0
    verdicts = json.loads((rep / "verdicts.json").read_text())
    margins = [b["margin"] for b in verdicts["bounds"] if b["id"] == "eq17_z1_envelope"]
    assert min(m for m in margins if m is not None) == doc["best_robustness"]


def test_same_history_with_one_or_two_workers():
    # Trial t draws from SeedSequence(seed).spawn(T)[t] wherever it runs.
    spec = _spec(spec="always(clearance_2 >= 0.4)", optimizer="de", budget=3, trials=2)
    assert history_csv(run_falsification(spec, workers=2)) == history_csv(run_falsification(spec, workers=1))


def test_cli_interrupted_then_resumed_equals_uninterrupted(tmp_path, monkeypatch, capsys):
    import campaigns.falsify as fz

    argv = ["falsify", "paper", "--set", f"duration={DURATION}", "--semantics", "sampled", "--spec",
            "always(clearance_1 >= 0.2)", "--over", "poses=0.1", "--optimizer", "random", "--budget", "2",
            "--trials", "3", "--workers", "1", "--no-progress", "--out"]
    assert main(argv + [str(tmp_path / "whole")]) == 0
    real = fz.run_trial

    def interrupted(spec_dict, t, *a, **k):
        if t == 2:
            raise KeyboardInterrupt
        return real(spec_dict, t, *a, **k)

    monkeypatch.setattr(fz, "run_trial", interrupted)
    out = tmp_path / "cut"
    assert main(argv + [str(out)]) == 130
    assert not out.exists() and "resumes" in capsys.readouterr().err
    assert len(list((tmp_path / "cut.partial" / "store").glob("chunk-*.json"))) == 2
    monkeypatch.setattr(fz, "run_trial", real)
    assert main(argv + [str(out)]) == 0
    assert not (tmp_path / "cut.partial").exists()
    assert (out / "history.csv").read_text() == (tmp_path / "whole" / "history.csv").read_text()


def test_continuous_semantics_point_equals_the_run_alone():
    spec = _spec(spec="always(z1_2 <= 10)", semantics="continuous", budget=1, trials=1)
    sc = scenario.from_dict(spec.scenario)
    spec = FalsifySpec(**{**spec.to_dict(), "over": ("headings=0.1",),
                          "scenario": scenario.to_raw(scenario.with_overrides(sc, {"duration": 1.0}))})
    pr = Problem(spec)
    r, status = pr.evaluate_unit(np.array([[0.25, 0.5, 1.0]]))
    from formation_model import signals
    z1 = signals(simulate_scenario(pr.scenario(pr.space.from_unit([0.25, 0.5, 1.0])),
                                   semantics="continuous"))["z1"][:, 2]
    assert status == ["finished"] and r[0] == pytest.approx(10 - z1.max(), abs=1e-12)


def test_trials_and_chunks_go_through_the_one_job_runner(monkeypatch, tmp_path):
    from campaigns import execute
    from campaigns.ensemble import run_ensemble

    keys = []
    real = execute.JobRunner.run

    def spy(self, jobs, finished):
        jobs = list(jobs)
        keys.extend(key.split("-")[0] for key, *_ in jobs)
        return real(self, jobs, finished)

    monkeypatch.setattr(execute.JobRunner, "run", spy)
    run_falsification(_spec(spec="always(clearance_2 >= 0.4)", budget=2, trials=2), workers=1)
    base = scenario.load("paper", overrides={"duration": 1.0, "semantics": "sampled"})
    run_ensemble(base, runs=2, out=tmp_path / "e", workers=1, progress=False)
    assert keys == ["trial", "trial", "chunk"]


def test_a_trial_job_gives_the_same_result_in_process_and_on_local_processes():
    from campaigns.execute import JobRunner
    from campaigns.falsify import run_trial

    spec = _spec(spec="always(clearance_2 >= 0.4)", optimizer="de", budget=3, trials=2)
    jobs = [(f"trial-test-{t}", run_trial, (spec.to_dict(), t), t) for t in range(2)]
    got = {}
    for workers in (1, 2):  # in this process; a LocalCluster of two processes on 127.0.0.1
        out = {}
        with JobRunner(workers) as runner:
            assert runner.in_process == (workers == 1)
            assert runner.run(jobs, out.__setitem__) == 2
        got[workers] = {t: {k: v for k, v in doc.items() if k != "time_s"} for t, doc in out.items()}
    assert got[1] == got[2] and sorted(got[1]) == [0, 1]
