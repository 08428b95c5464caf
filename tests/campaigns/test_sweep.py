"""Sweeps: grid margins against proofs.check at each point, refusals, ensembles per point."""

import csv

import numpy as np
import pytest

import proofs
from campaigns.space import SpaceError
from campaigns.sweep import MAX_POINTS, run_sweep
from formation_model import scenario


@pytest.fixture(scope="module")
def base():
    return scenario.load("paper", overrides={"duration": 2.0, "semantics": "sampled"})


def _csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_grid_matches_the_scalar_check_at_every_point(base, tmp_path):
    out = tmp_path / "sw"
    summary = run_sweep(base, ["K_f=0.5:6:5", "rho_f=0.01:1:4"], out=out, progress=False)
    rows = _csv(out / "grid.csv")
    assert len(rows) == summary["points"] == 20
    assert list(rows[0])[:6] == ["K_f", "rho_f", "admissible", "n_failed", "first_failed", "min_margin"]
    for r in rows:
        sc = scenario.with_overrides(base, {"K_f": float(r["K_f"]), "rho_f": float(r["rho_f"])})
        res = proofs.check(sc.params, sc.variants, lemmas=False, feasibility=False)
        failed = [c.id for c in res.conditions if not c.holds]
        assert r["admissible"] == ("true" if not failed else "false")
        assert int(r["n_failed"]) == len(failed)
        assert r["first_failed"] == (failed[0] if failed else "")
        margins = [c.margin if np.isfinite(c.margin) else -np.inf for c in res.conditions]
        assert float(r["min_margin"]) == pytest.approx(min(margins), rel=1e-12, abs=1e-12)
    assert summary["admissible_points"] == sum(r["admissible"] == "true" for r in rows)
    assert (out / "figures" / "admissible.png").exists() and (out / "report.html").exists()


@pytest.mark.parametrize("grid,field", [
    (["speed=1:2:3"], "speed"),
    (["K_f=1:2:0"], "K_f"),
    (["K_f=1:2"], "K_f"),
    (["K_f=-1:2:3"], "K_f"),
    (["K_f=1:2:3", "K_f=1:3:3"], "K_f"),
])
def test_bad_grids_refused(base, tmp_path, grid, field):
    with pytest.raises(SpaceError) as exc:
        run_sweep(base, grid, out=tmp_path / "x", progress=False)
    assert exc.value.field == field
    assert not (tmp_path / "x").exists()


def test_large_grid_needs_yes(base, tmp_path):
    side = int(np.ceil(np.sqrt(MAX_POINTS + 1)))
    with pytest.raises(SpaceError, match="--yes"):
        run_sweep(base, [f"K_f=1:2:{side}", f"rho_f=0.1:1:{side}"], out=tmp_path / "x", progress=False)


def test_runs_per_point_give_fractions_recounted_from_runs_csv(base, tmp_path):
    out = tmp_path / "swr"
    run_sweep(base, ["K_f=2:4:2"], out=out, runs=2, workers=1, progress=False)
    grid = _csv(out / "grid.csv")
    runs = _csv(out / "runs.csv")
    assert len(grid) == 2 and len(runs) == 4
    for p, g in enumerate(grid):
        mine = [r for r in runs if int(r["run"]) // 2 == p]
        assert all(float(r["K_f"]) == float(g["K_f"]) for r in mine)
        k = sum(r["status"] == "finished" for r in mine)
        assert float(g["fraction_finished"]) == k / 2
        k = sum(r["conj5_z1_0_holds"] != "false" for r in mine)
        assert float(g["fraction_conj5_z1_follower[0]"]) == k / 2


def test_export_of_a_sweep_run_carries_its_grid_value(base, tmp_path):
    from campaigns.export import export_run

    out = tmp_path / "swr"
    run_sweep(base, ["K_f=2:4:2"], out=out, runs=2, workers=1, progress=False)
    runs = _csv(out / "runs.csv")
    sc = scenario.load(export_run(out, 3, tmp_path / "r3.toml"))
    assert sc.params["K_f"] == float(runs[3]["K_f"]) == 4.0
    assert sc.seed == int(runs[3]["seed"])
