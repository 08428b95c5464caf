"""``formation ensemble --rare`` and ``formation sensitivity`` on short ``paper`` runs; bad input is one line."""

import json
import sys

import pytest

from formation.cli import main

pytest.importorskip("openturns")
pytest.importorskip("SALib")

#: Short runs of the paper scenario, in this process, no solution check (tests/campaigns check it).
COMMON = ["--duration", "2", "--semantics", "sampled", "--workers", "1", "--check-rate", "0"]


def _error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


def test_rare_bound(tmp_path, capsys):
    out = tmp_path / "r"
    rc = main(["ensemble", "paper", "--rare", "min_separation:0", "--level", "1.1", "--perturb", "poses=0.1",
               "--runs", "20", *COMMON, "--out", str(out)])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["kind"] == "rare" and s["objective"] == {"kind": "bound", "text": "min_separation:0"}
    line = capsys.readouterr().out.splitlines()[0]
    assert line.startswith("P(min_separation:0 robustness < 1.1) = ")
    assert f"{s['rare']['simulations']} simulations" in line


def test_rare_spec_matches_the_bound_it_restates(tmp_path):
    # clearance_0 is the distance the min_separation bound reads: always(clearance_0 >= 1.1) has
    # robustness min clearance - 1.1, so P(robustness < 0) is P(min_separation margin < 1.1).
    args = ["--perturb", "poses=0.1", "--runs", "20", *COMMON]
    assert main(["ensemble", "paper", "--rare", "--spec", "always(clearance_0 >= 1.1)", *args,
                 "--out", str(tmp_path / "spec")]) == 0
    spec = json.loads((tmp_path / "spec" / "summary.json").read_text())["rare"]
    assert spec["reached"] and spec["failing"]
    assert all(f["robustness"] < 0 for f in spec["failing"])


@pytest.mark.parametrize("argv, words", [
    (["--rare"], "--rare needs BOUND[:FOLLOWER] or --spec"),
    (["--rare", "nope:0"], "unknown bound id"),
    (["--spec", "always(clearance_0 >= 1)"], "--rare --spec FORMULA"),
    (["--rare", "min_separation:0", "--perturb", "seed"], "disturbance=K"),
    (["--rare", "min_separation:0", "--runs", "25"], "multiple of 1/p0 = 10"),
    (["--rare", "min_separation:0", "--half-width", "0.1"], "--half-width does not apply"),
])
def test_rare_bad_input_is_one_line(tmp_path, capsys, argv, words):
    base = ["ensemble", "paper", "--perturb", "poses=0.1", "--runs", "20", *COMMON, "--out", str(tmp_path / "x")]
    # later options win: --runs 25 replaces 20
    rc = main(base + argv)
    assert rc == 2
    line = _error_line(capsys)
    assert line.startswith("formation ensemble: error:") and words in line, line
    assert not (tmp_path / "x").exists()


def test_missing_libraries_name_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "openturns", None)
    assert main(["ensemble", "paper", "--rare", "min_separation:0", "--perturb", "poses=0.1", "--runs", "20",
                 *COMMON, "--out", str(tmp_path / "r")]) == 2
    assert "pip install 'formation-hybrid[rare]'" in _error_line(capsys)
    monkeypatch.setitem(sys.modules, "SALib", None)
    monkeypatch.setitem(sys.modules, "SALib.sample", None)
    assert main(["sensitivity", "paper", "--perturb", "poses=0.1", "--runs", "80", *COMMON,
                 "--out", str(tmp_path / "s")]) == 2
    assert "pip install 'formation-hybrid[rare]'" in _error_line(capsys)


def test_sensitivity_runs_too_small_names_the_minimum(tmp_path, capsys):
    # poses of 3 followers and headings: G = 4 groups, N (G + 2) runs with N >= 16.
    rc = main(["sensitivity", "paper", "--perturb", "poses=0.1", "--perturb", "headings=0.1", "--runs", "95",
               *COMMON, "--out", str(tmp_path / "s")])
    assert rc == 2
    line = _error_line(capsys)
    assert "too small for 4 Sobol groups" in line and "at least 96" in line
    assert not (tmp_path / "s").exists()


def test_sensitivity_command(tmp_path, capsys):
    out = tmp_path / "s"
    assert main(["sensitivity", "paper", "--perturb", "poses=0.1", "--runs", "80", *COMMON, "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["groups"] == ["poses_0", "poses_1", "poses_2"] and s["runs"] == 80
    assert capsys.readouterr().out.startswith("80 runs (N = 16, groups poses_0, poses_1, poses_2)")
