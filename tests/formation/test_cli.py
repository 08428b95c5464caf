"""``formation`` end to end, in-process through ``formation.cli.main`` (subprocess only for
``python -m formation`` and Ctrl-C)."""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import formation.commands.report as report_cmd
import formation.commands.simulate as simulate_cmd
import formation.commands.zeno as zeno_cmd
from formation.cli import main
from formation.common import PROGRESS_WORK, RunEstimate, estimate_run, wants_progress
from formation_model import scenario
from hybrid.atomic import atomic_output_dir, output_kind

ROOT = Path(__file__).resolve().parents[2]
SHORT = ["--semantics", "sampled", "--duration", "2"]


def _one_error_line(capsys, command):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith(f"formation {command}: error: ")
    return err[0]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "short"
    assert main(["simulate", "paper", *SHORT, "--out", str(out)]) == 0
    return out


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail if a command starts simulating: refusals must come before any work."""
    def refuse(*a, **k):
        raise AssertionError("simulated although the input was refused")

    for module in (simulate_cmd, report_cmd, zeno_cmd):
        monkeypatch.setattr(module, "simulate_scenario", refuse)


def test_python_dash_m_formation_help():
    r = subprocess.run([sys.executable, "-m", "formation", "--help"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0
    for command in ("simulate", "check", "report", "zeno"):
        assert command in r.stdout


def test_simulate_writes_a_marked_folder(run_dir):
    assert sorted(os.listdir(run_dir)) == [".output-kind", "summary.json", "trace.npz"]
    assert output_kind(run_dir) == "simulate"
    doc = json.loads((run_dir / "summary.json").read_text())
    assert doc["status"] == "finished" and doc["duration"] == 2.0


@pytest.mark.parametrize("as_file", [False, True])
def test_zeno_on_a_run_folder_and_on_its_trace_file(run_dir, capsys, as_file):
    target = run_dir / "trace.npz" if as_file else run_dir
    assert main(["zeno", str(target), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    summary = json.loads((run_dir / "summary.json").read_text())
    # Two computations of the same fact: the summary counts the trace's events,
    # the Zeno analysis its switches per agent.
    assert {a: v["switches"] for a, v in doc["agents"].items()} == summary["switches"]
    assert doc["run_status"] == "finished"


@pytest.mark.parametrize("option", [["--set", "K_f=2"], ["--semantics", "sampled"], ["--duration", "3"],
                                    ["--seed", "4"]])
def test_zeno_refuses_simulation_options_with_a_trace(run_dir, capsys, option):
    assert main(["zeno", str(run_dir), *option]) == 2
    line = _one_error_line(capsys, "zeno")
    assert option[0] in line and "only apply when TARGET is a scenario" in line


def test_zeno_on_a_file_that_is_not_a_trace(tmp_path, capsys):
    bad = tmp_path / "trace.npz"
    bad.write_bytes(os.urandom(256))
    assert main(["zeno", str(bad)]) == 2
    _one_error_line(capsys, "zeno")
    assert main(["zeno", str(tmp_path / "missing.npz")]) == 2
    assert "does not exist" in _one_error_line(capsys, "zeno")


def test_report_refuses_a_trace_of_another_scenario(run_dir, tmp_path, capsys, no_simulation):
    out = tmp_path / "rep"
    assert main(["report", "paper", *SHORT, "--set", "K_f=4.0", "--trace", str(run_dir), "--out", str(out)]) == 2
    assert "K_f" in _one_error_line(capsys, "report")
    assert not out.exists()


def test_duplicated_set_is_refused(capsys, no_simulation, tmp_path):
    assert main(["simulate", "paper", "--set", "K_f=2", "--set", "K_f=3", "--out", str(tmp_path / "o")]) == 2
    assert "--set K_f: given twice" in _one_error_line(capsys, "simulate")


@pytest.mark.parametrize("command", ["simulate", "report", "zeno"])
@pytest.mark.parametrize("duration", ["1e9", "1e308"])
def test_absurd_durations_are_refused_with_the_estimate(capsys, no_simulation, tmp_path, command, duration):
    args = [command, "paper", "--duration", duration]
    if command != "zeno":
        args += ["--out", str(tmp_path / "o")]
    assert main(args) == 2
    line = _one_error_line(capsys, command)
    assert "MB" in line and "--max-trace-mb" in line
    assert not (tmp_path / "o").exists()


def test_the_limit_can_be_raised(capsys, no_simulation, tmp_path):
    # 1e9 s / 0.01 s = 1e11 samples x 256 bytes = 2.56e13 bytes = 2.56e7 MB (hand count, 3 followers).
    assert main(["simulate", "paper", "--duration", "1e9", "--out", str(tmp_path / "o")]) == 2
    assert "2.56e+07 MB" in _one_error_line(capsys, "simulate")
    with pytest.raises(AssertionError, match="simulated although"):
        main(["simulate", "paper", "--duration", "1e9", "--max-trace-mb", "3e7", "--out", str(tmp_path / "o")])


@pytest.mark.parametrize("out", ["", "FILE", "FILE/sub"])
def test_unusable_out_is_refused_before_the_work(capsys, no_simulation, tmp_path, out):
    afile = tmp_path / "a_file"
    afile.write_text("keep me")
    out = out.replace("FILE", str(afile))
    for command in ("simulate", "report"):
        assert main([command, "paper", *SHORT, "--out", out]) == 2
        _one_error_line(capsys, command)
    assert afile.read_text() == "keep me"


def test_other_kind_needs_force(run_dir, capsys, no_simulation):
    assert main(["report", "paper", *SHORT, "--out", str(run_dir)]) == 2
    assert "--force" in _one_error_line(capsys, "report")
    assert output_kind(run_dir) == "simulate"


def test_disk_full_is_exit_2_and_nothing_partial(monkeypatch, tmp_path, capsys):
    import errno

    import hybrid

    def full(self, path):
        Path(path).write_bytes(b"half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(hybrid.Trace, "save", full)
    assert main(["simulate", "paper", *SHORT, "--out", str(tmp_path / "o")]) == 2
    assert "disk is full" in _one_error_line(capsys, "simulate")
    assert os.listdir(tmp_path) == []


def test_keyboard_interrupt_in_process(monkeypatch, tmp_path, capsys):
    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(simulate_cmd, "simulate_scenario", interrupted)
    assert main(["simulate", "paper", "--out", str(tmp_path / "o")]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "interrupted" in err[0] and "nothing was written" in err[0]
    assert os.listdir(tmp_path) == []
    with atomic_output_dir(tmp_path / "o", "simulate") as older:
        (older / "trace.npz").write_text("earlier run")
    assert main(["simulate", "paper", "--out", str(tmp_path / "o")]) == 130
    assert "earlier contents" in capsys.readouterr().err
    assert (tmp_path / "o" / "trace.npz").read_text() == "earlier run"


def _start_and_wait_for_the_simulation(out):
    # Without numba, so that where the signal lands does not depend on the
    # state of numba's cache (formation.entry.script exits without the
    # finalizers that a signal inside numba's LLVM bindings would leave
    # raising); these tests are about the outputs.
    env = {**os.environ, "FORMATION_NUMBA": "0"}
    proc = subprocess.Popen([sys.executable, "-m", "formation", "simulate", "paper", "--semantics", "continuous",
                             "--out", str(out)], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env)
    # The temporary sibling appears once the output is checked, just before the simulation starts.
    deadline = time.monotonic() + 60
    while not any(p.name.startswith(".partial-") for p in out.parent.iterdir()):
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
        time.sleep(0.05)
    time.sleep(0.3)
    return proc


def test_ctrl_c_during_a_continuous_run_leaves_nothing(tmp_path):
    proc = _start_and_wait_for_the_simulation(tmp_path / "run")
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "interrupted" in lines[0] and "Traceback" not in stderr
    assert os.listdir(tmp_path) == []


def test_kill_9_leaves_no_folder_under_the_name_and_the_next_run_cleans_up(tmp_path):
    out = tmp_path / "run"
    proc = _start_and_wait_for_the_simulation(out)
    proc.kill()
    proc.communicate(timeout=60)
    assert not out.exists() and len(os.listdir(tmp_path)) == 1  # only the killed run's temporary sibling
    assert main(["simulate", "paper", *SHORT, "--out", str(out)]) == 0
    assert os.listdir(tmp_path) == ["run"]


def test_estimate_matches_a_real_trace(run_dir):
    import hybrid

    trace = hybrid.Trace.load(run_dir / "trace.npz")
    stored = sum(np.asarray(a).nbytes for a in (trace.t, trace.j, trace.x, trace.modes))
    est = estimate_run(scenario.load("paper", overrides={"duration": 2.0, "semantics": "sampled"}))
    # 2 s / 0.01 s + 1 = 201 samples; 3 followers x 9 states = 27.
    assert (est.samples, est.state_size, est.n_followers) == (201, 27, 3)
    assert trace.x.shape[1] == est.state_size  # STATES_PER_FOLLOWER held to the model
    # Events add a few stored samples; the estimate is within 5 % of what the engine stores.
    assert abs(est.trace_bytes - stored) <= 0.05 * stored


class _Tty:
    def __init__(self, tty):
        self.tty = tty

    def isatty(self):
        return self.tty


def test_progress_is_decided_by_samples_times_followers():
    paper = estimate_run(scenario.load("paper", overrides={"semantics": "sampled"}))
    assert paper.work == 6001 * 3 < PROGRESS_WORK  # a couple of seconds: no bar
    # issue 11: t_s = 1e-4 over 600 s printed nothing for minutes: 6e6 samples x 3 followers.
    long = estimate_run(scenario.load("paper", overrides={"semantics": "sampled", "duration": 600.0,
                                                          "t_s": 1e-4}))
    assert long.work == (6_000_000 + 1) * 3
    assert wants_progress(long, stream=_Tty(True)) and not wants_progress(paper, stream=_Tty(True))
    assert not wants_progress(long, stream=_Tty(False))  # no bar in a log file unless asked
    asked = type("A", (), {"progress": True})()
    assert wants_progress(RunEstimate(1, 9, 1, 1, 1), asked, stream=_Tty(False))


def test_report_writes_a_whole_marked_folder_and_replaces_it(tmp_path, capsys):
    out = tmp_path / "rep"
    with atomic_output_dir(out, "report") as older:  # an earlier report, with a figure the new one lacks
        (older / "figures").mkdir()
        (older / "figures" / "stale.png").write_bytes(b"old")
    assert main(["report", "paper", *SHORT, "--ensemble", "0", "--out", str(out)]) == 0  # same kind: replaced
    assert {"report.html", "report.md", "verdicts.json", ".output-kind"} <= set(os.listdir(out))
    assert output_kind(out) == "report"
    assert not (out / "figures" / "stale.png").exists()
    assert sorted(os.listdir(tmp_path)) == ["rep"]
    assert "written to" in capsys.readouterr().out


def test_zeno_of_a_scenario_simulates_it_once(monkeypatch, capsys):
    calls = []
    real = zeno_cmd.simulate_scenario

    def counted(sc, **kw):
        calls.append(sc.duration)
        return real(sc, **kw)

    monkeypatch.setattr(zeno_cmd, "simulate_scenario", counted)
    assert main(["zeno", "paper", *SHORT, "--json"]) == 0
    assert calls == [2.0]
    assert json.loads(capsys.readouterr().out)["run_status"] == "finished"


def test_report_reuses_a_trace_without_simulating(run_dir, tmp_path, capsys, no_simulation):
    out = tmp_path / "rep"
    assert main(["report", "paper", *SHORT, "--ensemble", "0", "--trace", str(run_dir), "--out", str(out)]) == 0
    doc = json.loads((out / "verdicts.json").read_text())
    summary = json.loads((run_dir / "summary.json").read_text())
    assert doc["status"] == summary["status"] == "finished"


def _trace_without(run_dir, tmp_path, key):
    """A copy of the run's trace whose parameter record lacks ``key``."""
    with np.load(run_dir / "trace.npz", allow_pickle=False) as data:
        arrays = dict(data)
    meta = json.loads(str(arrays["meta"]))
    del meta["params"][key]
    arrays["meta"] = np.array(json.dumps(meta))
    path = tmp_path / "trace.npz"
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("command", ["zeno", "report"])
def test_a_trace_whose_record_the_model_cannot_run_is_refused(run_dir, tmp_path, capsys, no_simulation, command):
    bad = _trace_without(run_dir, tmp_path, "meeting_band")
    args = ["zeno", str(bad)] if command == "zeno" else \
        ["report", "paper", *SHORT, "--trace", str(bad), "--out", str(tmp_path / "rep")]
    assert main(args) == 2
    assert "record.meeting_band" in _one_error_line(capsys, command)
    assert not (tmp_path / "rep").exists()


def test_a_start_within_lambda_is_warned_not_refused(tmp_path, capsys):
    toml = tmp_path / "close.toml"
    # follower 0 starts 0.05 m from follower 1, inside lambda (0.5 m in `paper`)
    sc = scenario.load("paper")
    robots = [list(map(float, r)) for r in sc.record()["robots"]]
    robots[0][:2] = [robots[1][0] + 0.05, robots[1][1]]
    toml.write_text(f'base = "paper"\nrobots = {robots}\n', encoding="utf-8")
    assert main(["simulate", str(toml), *SHORT, "--out", str(tmp_path / "run")]) in (0, 1)
    err = capsys.readouterr().err
    assert "formation: warning:" in err and "within lambda" in err
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["warnings"]


def _rows_without_wall_time(path):
    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in csv.DictReader(f)]


def test_report_evidence_is_the_ensemble_of_the_same_runs(tmp_path, capsys):
    rep, ens = tmp_path / "rep", tmp_path / "ens"
    assert main(["report", "paper", *SHORT, "--ensemble", "3", "--workers", "1", "--no-progress",
                 "--out", str(rep)]) == 0
    assert "evidence over 3 perturbed runs (seed, poses=0.1)" in capsys.readouterr().out
    # the same campaign run on its own: the report's evidence is exactly its summary
    assert main(["ensemble", "paper", *SHORT, "--runs", "3", "--perturb", "seed", "--perturb", "poses=0.1",
                 "--workers", "1", "--no-progress", "--out", str(ens)]) == 0
    doc = json.loads((rep / "verdicts.json").read_text())
    alone = json.loads((ens / "summary.json").read_text())
    assert doc["ensemble"]["runs"] == 3
    assert doc["ensemble"]["verdicts"] == alone["verdicts"]
    assert _rows_without_wall_time(rep / "ensemble" / "runs.csv") == _rows_without_wall_time(ens / "runs.csv")
    assert "Evidence over 3 runs" in (rep / "report.md").read_text()


def test_report_ensemble_options_refused_without_ensemble(tmp_path, capsys, no_simulation):
    assert main(["report", "paper", "--ensemble", "0", "--workers", "2", "--out", str(tmp_path / "r")]) == 2
    assert "only apply with --ensemble" in _one_error_line(capsys, "report")
    assert main(["report", "paper", "--ensemble", "-1", "--out", str(tmp_path / "r")]) == 2
    assert "--ensemble -1" in _one_error_line(capsys, "report")
    assert not (tmp_path / "r").exists()
