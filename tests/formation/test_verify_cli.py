"""``formation verify DIR|TRACE.npz``: 0 for a solution, 1 for an altered trace, 2 for no trace."""

import dataclasses
import json

import numpy as np
import pytest

import hybrid
from formation.cli import main


@pytest.fixture(scope="module")
def sampled_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("verify") / "run"
    assert main(["simulate", "paper", "--semantics", "sampled", "--duration", "3", "--out", str(out)]) == 0
    return out


def _altered(trace, x):
    fields = {f.name: getattr(trace, f.name) for f in dataclasses.fields(trace)}
    fields["x"] = x
    return hybrid.Trace(**fields)


def test_sampled_run_is_a_solution(sampled_run, capsys):
    capsys.readouterr()
    assert main(["verify", str(sampled_run)]) == 0
    out = capsys.readouterr().out
    assert "verdict: solution" in out and "violations: none" in out
    assert main(["verify", str(sampled_run / "trace.npz"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["ok"] is True and doc["semantics"] == "sampled" and doc["worst_residual"] <= 1.0
    assert doc["n_samples"] == 301


def test_altered_segment_is_not_a_solution(sampled_run, tmp_path, capsys):
    tr = hybrid.Trace.load(sampled_run / "trace.npz")
    x = tr.x.copy()
    seg = slice(100, 120)                       # 0.2 s of regular samples
    x[seg] *= 1.0 + 1e-3
    path = tmp_path / "altered.npz"
    _altered(tr, x).save(path)
    capsys.readouterr()
    assert main(["verify", str(path)]) == 1
    out = capsys.readouterr().out
    assert "verdict: not a solution" in out and "zoh" in out
    assert main(["verify", str(path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    times = sorted(v["t"] for v in doc["violations"])
    # the first altered sample does not follow from its predecessor, nor the first honest one after it
    assert times[0] == pytest.approx(1.0) and times[-1] == pytest.approx(1.2)
    assert {v["kind"] for v in doc["violations"]} == {"zoh"}


def test_garbage_file_is_bad_input(tmp_path, capsys):
    bad = tmp_path / "trace.npz"
    bad.write_bytes(b"not a trace")
    capsys.readouterr()
    assert main(["verify", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("formation verify: error: ")


def test_continuous_run_is_a_solution(tmp_path, capsys):
    # before the engine stopped at the disturbance's hold instants (t = k rand_hold, where d
    # jumps) the solver stepped over them and this run missed its tolerance by up to ~300x there
    out = tmp_path / "run"
    assert main(["simulate", "paper", "--semantics", "continuous", "--duration", "3", "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["verify", str(out)]) == 0
    # the model's bound, the one campaigns count runs by, sample by sample
    capsys.readouterr()
    assert main(["verify", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    from formation_model.simulation import SOLUTION_FACTOR
    assert doc["factor"] == SOLUTION_FACTOR == 1000.0 and doc["tolerances"]["window"] == 1
    # one segment's states altered by 1e-2 (relative) is not a solution. The bound of
    # 1000 units at rtol = atol = 1e-6 accepts up to about 1e-3 (1 + |x|), so an
    # alteration of 1e-3 sits at it (816 units on this run): the certificate is no
    # sharper than the model's own solver error, up to 650 units (SOLUTION_FACTOR)
    tr = hybrid.Trace.load(out / "trace.npz")
    x = tr.x.copy()
    inner = (tr.t > 1.0) & (tr.t < 1.2) & (tr.j == tr.j[tr.t > 1.0][0])
    x[inner] *= 1.0 + 1e-2
    path = tmp_path / "altered.npz"
    _altered(tr, x).save(path)
    assert main(["verify", str(path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc["counts"]["residual"] >= 1 and doc["worst_residual"] > 1000.0


def test_continuous_segment_altered_by_1e_3_is_not_a_solution(tmp_path, capsys):
    # issue 16: a stored segment (between two jumps) whose states are altered by 1e-3
    # (relative) is refused. Within a segment such an alteration sits at the solver's own error
    # (the test above), but the jumps that bound it no longer join: each post-jump state must
    # equal the reset of its pre-jump state to round-off (zoh_tol). The paper run's first jumps:
    # followers 0 and 2 enter avoidance at 10.565 s and leave it at 10.735 s (segment j = 2).
    # The trace from 10.4 s is checked (a trace's check starts at its first sample).
    out = tmp_path / "run"
    assert main(["simulate", "paper", "--semantics", "continuous", "--duration", "11", "--out", str(out)]) == 0
    tr = hybrid.Trace.load(out / "trace.npz")
    assert [(e.agent, e.edge) for e in tr.events] == [
        ("follower[0]", "rendezvous->avoidance"), ("follower[2]", "rendezvous->avoidance"),
        ("follower[0]", "avoidance->rendezvous"), ("follower[2]", "avoidance->rendezvous")]
    k0 = int(np.searchsorted(tr.t, 10.4))
    tail = dataclasses.replace(tr, t=tr.t[k0:], j=tr.j[k0:], x=tr.x[k0:], modes=tr.modes[k0:])
    honest = tmp_path / "tail.npz"
    tail.save(honest)
    capsys.readouterr()
    assert main(["verify", str(honest)]) == 0
    seg = tail.j == 2
    assert seg.sum() > 10 and tail.j.max() > 2 and tail.j[0] < 2    # jumps on both sides of it
    x = tail.x.copy()
    x[seg] *= 1.0 + 1e-3
    path = tmp_path / "altered.npz"
    _altered(tail, x).save(path)
    capsys.readouterr()
    assert main(["verify", str(path), "--json"]) == 1
    doc = json.loads(capsys.readouterr().out)
    resets = [v for v in doc["violations"] if v["kind"] == "reset"]
    # into the segment at 10.565 s and out of it at 10.735 s
    assert len(resets) == 2 and resets[0]["t"] < resets[1]["t"]
    assert all("post-jump state differs from the pre-jump state" in v["detail"] for v in resets)
