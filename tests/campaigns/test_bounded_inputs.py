"""Issue 17: every campaign input bounded and refused before any work, in one line.

Each case was a traceback, a hang or gigabytes of memory before its fix; each
test checks the refusal (exit status 2, one line naming the field) and that it
comes before any work (no output folder, bounded time and memory).
"""

from __future__ import annotations

import time
import tomllib
import tracemalloc
from pathlib import Path

import pytest

from campaigns.execute import MAX_CAMPAIGN_RUNS, Chunks, chunks_of
from campaigns.space import SpaceError, parse_space
from campaigns.stl import MAX_SPEC_DEPTH, MAX_SPEC_OPERATORS, SpecError, compile_requirement
from campaigns.sweep import parse_grid_specs, run_sweep
from formation.cli import main
from formation_model import scenario as scenario_mod

ROOT = Path(__file__).resolve().parents[2]
#: A refusal comes before any run: well under the seconds a run would take.
REFUSAL_S = 5.0
#: Memory a refusal may allocate (the 10**9-point grid allocated 8 GB).
REFUSAL_BYTES = 20e6
FAST = ["--duration", "2", "--semantics", "sampled"]


@pytest.fixture(scope="module")
def base():
    return scenario_mod.load("paper", overrides={"duration": 2.0, "semantics": "sampled"})


def refused(capsys, argv, field):
    """Run the CLI; assert exit 2 and one ``formation CMD: error: FIELD ...`` line; return it."""
    t0 = time.perf_counter()
    rc = main(argv)
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, err
    assert len(err) == 1, err
    assert err[0].startswith(f"formation {argv[0]}: error: {field}"), err[0]
    assert elapsed < REFUSAL_S + 10, elapsed  # scenario loading included
    return err[0]


# -- 6: a perturbed or swept t_s / duration ----------------------------------------------------


@pytest.mark.parametrize("spec", ["t_s=0.01:0.02", "duration=1:2"])
def test_time_grid_names_are_not_perturbed(base, spec):
    with pytest.raises(SpaceError, match="one time grid"):
        parse_space([spec], base)


def test_time_grid_not_swept(base):
    with pytest.raises(SpaceError, match="one time grid"):
        parse_grid_specs(["t_s=0.01:0.02:3"], base)


@pytest.mark.parametrize("argv", [
    ["ensemble", "paper", "--runs", "4", "--perturb", "t_s=0.01:0.02", "--workers", "1"],
    ["sweep", "paper", "--grid", "t_s=0.01:0.02:3", "--runs", "2", "--workers", "1"],
    ["report", "paper", "--ensemble", "2", "--perturb", "t_s=0.01:0.02", "--workers", "1"],
])
def test_time_grid_cli(capsys, tmp_path, argv):
    line = refused(capsys, argv + FAST + ["--out", str(tmp_path / "out")], "t_s")
    assert "one time grid" in line
    assert not (tmp_path / "out").exists()


def test_overflowing_poses_named(capsys, tmp_path):
    line = refused(capsys, ["ensemble", "paper", "--runs", "4", "--perturb", "poses=1e308", "--workers", "1"]
                   + FAST + ["--out", str(tmp_path / "o")], "poses")
    assert "overflow" in line


# -- 7: campaigns above a stated count ---------------------------------------------------------


@pytest.mark.parametrize("argv,field", [
    (["ensemble", "paper", "--runs", "1000000000"], "--runs"),
    (["report", "paper", "--ensemble", "1000000000"], "--ensemble"),
    (["falsify", "paper", "--bound", "min_separation", "--over", "poses=0.1", "--budget", "100000000",
      "--trials", "100000000"], "--budget x --trials"),
])
def test_huge_campaign_refused_with_estimate(capsys, tmp_path, argv, field):
    line = refused(capsys, argv + FAST + ["--out", str(tmp_path / "out")], field)
    assert f"more than {MAX_CAMPAIGN_RUNS} runs" in line and "--yes" in line
    assert " s = " in line and "GB" in line  # runs x seconds per run, memory
    assert not (tmp_path / "out").exists()


def test_chunks_are_lazy():
    tracemalloc.start()
    try:
        chunks = chunks_of(10 ** 9, 64)
        n = len(chunks)
        last = chunks[-1]
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert isinstance(chunks, Chunks)
    assert n == 15_625_000 and last == (10 ** 9 - 64, 10 ** 9)
    assert peak < 1e5
    assert list(chunks_of(130, 64)) == [(0, 64), (64, 128), (128, 130)] == chunks_of(130, 64)[:]


# -- 8: a huge grid counted before it is built -------------------------------------------------


def test_huge_grid_refused_before_allocation(base, tmp_path):
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(SpaceError, match="--yes"):
            run_sweep(base, ["chi=0:0.1:1e9"], out=tmp_path / "s", workers=1, progress=False)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - t0 < REFUSAL_S
    assert peak < REFUSAL_BYTES
    assert not (tmp_path / "s").exists()


# -- 9-11: STL formulas -------------------------------------------------------------------------

ATOM = "(clearance_0 >= 0)"


@pytest.mark.parametrize("formula,rule", [
    ("always[0:1e12](clearance_0 >= 0)", "beyond the run"),
    ("always[0:1e308](clearance_0 >= 0)", "beyond the run"),
    ("always[0:1e309](clearance_0 >= 0)", "finite"),
    ("always[5:1](clearance_0 >= 0)", "reversed"),
    ("always[-1:1](clearance_0 >= 0)", "negative"),
    ("always[0:a](clearance_0 >= 0)", "must be [LO:HI]"),
    (" and ".join([ATOM] * 3000), "characters"),
    (" and ".join([ATOM] * (MAX_SPEC_OPERATORS // 2 + 1)), "operators"),
    ("not " * 500 + ATOM, "operators"),
    ("not " * (MAX_SPEC_DEPTH + 1) + ATOM, "deep"),
    ("(" * 1000 + "clearance_0 >= 0" + ")" * 1000, "deep"),
    ("always(" * 300 + "clearance_0 >= 0" + ")" * 300, "operators"),
    ("always(" * 20 + "clearance_0 >= 0" + ")" * 20, "deep"),
    ("x = 5", "not a requirement over the run's signals"),
    ("5 >= 3", "reads none"),
])
def test_stl_refusals(formula, rule):
    t0 = time.perf_counter()
    with pytest.raises(SpecError, match=None) as info:
        compile_requirement(formula, 3, 0.01, horizon=2.0)
    assert rule in str(info.value), str(info.value)
    assert time.perf_counter() - t0 < REFUSAL_S
    assert len(str(info.value).splitlines()) == 1


def test_stl_within_limits_accepted():
    req = compile_requirement("always[0:2](clearance_0 >= 0) and eventually[0s:500ms](z1_0 <= 10)", 3, 0.01,
                              horizon=2.0)
    assert set(req.variables) == {"clearance_0", "z1_0"}


@pytest.mark.parametrize("formula", ["always[5:1](clearance_0 >= 0)", "x = 5", "always[0:1e12](clearance_0 >= 0)"])
def test_stl_cli_one_line(capsys, tmp_path, formula):
    refused(capsys, ["falsify", "paper", "--spec", formula, "--over", "poses=0.1", "--budget", "2", "--trials",
                     "1", "--workers", "1"] + FAST + ["--out", str(tmp_path / "f")], "--spec")
    assert not (tmp_path / "f").exists() and not (tmp_path / "f.partial").exists()


# -- unknown keys across tables and --set -------------------------------------------------------


def test_unknown_keys_across_tables(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('base = "paper"\nfoo = 1\n[params]\nbogus = 1\n[variants]\ndenominatr = "corrected"\n')
    with pytest.raises(scenario_mod.ScenarioError) as info:
        scenario_mod.load(path, overrides={"zzz": 1})
    for name in ("foo", "params.bogus", "variants.denominatr", "zzz"):
        assert name in info.value.field


def test_unknown_set_names_all_named(capsys):
    line = refused(capsys, ["check", "paper", "--set", "bogus=1", "--set", "denominatr=corrected"], "bogus")
    assert "bogus, denominatr" in line


# -- rtamt is a core dependency -----------------------------------------------------------------


def test_rtamt_is_core():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert any(dep.split(">")[0].split("=")[0].strip() == "rtamt" for dep in project["dependencies"])
