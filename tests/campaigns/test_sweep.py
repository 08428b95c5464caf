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


# --- one margin column per condition, and which conditions the swept names reach ---------------------

#: eq. 13's bound on rho_rdv in the paper scenario, by hand: (v_L_max + eta_bar + eta_bar) / cos^2(kappa pi / 2)
#: = (0.5 + 0.05 + 0.05) / cos^2(pi / 4) = 1.2 (formation_model/paper.py).
EQ13_BOUND = (0.5 + 0.05 + 0.05) / np.cos(0.5 * np.pi / 2) ** 2
#: lambda_i - t_ca v_max with t_ca = (1 - k) pi / rho_2: 0.5 - 0.75 pi / 0.1 * 2, about -46.6.
LAMBDA_MARGIN = 0.5 - (1 - 0.25) * np.pi / 0.1 * 2.0


@pytest.fixture(scope="module")
def plane(base, tmp_path_factory):
    out = tmp_path_factory.mktemp("plane") / "sw"
    summary = run_sweep(base, ["rho_rdv=0.1:6:7", "rho_1=0.1:2.5:5"], out=out, progress=False)
    return out, summary, _csv(out / "grid.csv")


def test_each_condition_has_its_margin_column_equal_to_proofs(base, plane):
    out, summary, rows = plane
    ids = [c.id for c in proofs.check(base.params, base.variants, lemmas=False, feasibility=False).conditions]
    assert {f"margin_{i}" for i in ids} <= set(rows[0])
    for r in (rows[0], rows[13], rows[-1]):
        rho_rdv, rho_1 = float(r["rho_rdv"]), float(r["rho_1"])
        assert float(r["margin_rho_rdv_eq13"]) == pytest.approx(rho_rdv - EQ13_BOUND - rho_1, abs=1e-12)
        sc = scenario.with_overrides(base, {"rho_rdv": rho_rdv, "rho_1": rho_1})
        for c in proofs.check(sc.params, sc.variants, lemmas=False, feasibility=False).conditions:
            assert float(r[f"margin_{c.id}"]) == pytest.approx(c.margin, rel=1e-12, abs=1e-12), c.id
    # The columns other code reads stay where they were.
    assert list(rows[0])[:6] == ["rho_rdv", "rho_1", "admissible", "n_failed", "first_failed", "min_margin"]


def test_dependent_set_of_the_rho_rdv_rho_1_plane(plane):
    out, summary, rows = plane
    dep = summary["dependent_conditions"]
    assert {"rho_rdv_eq13", "v_rdv_le_v_max", "rho_1_le_speed_gap"} <= set(dep)
    assert "lambda_gt_tca_vmax[0]" not in dep and "bracket_neg[M=4]" not in dep
    indep = {c["id"]: c for c in summary["independent_conditions"]}
    assert set(indep).isdisjoint(dep)
    lam = indep["lambda_gt_tca_vmax[0]"]
    assert lam["margin"] == pytest.approx(LAMBDA_MARGIN, abs=1e-9) and lam["holds"] is False
    assert {float(r["margin_lambda_gt_tca_vmax[0]"]) for r in rows} == {lam["margin"]}
    # The minimum over the dependent conditions is what varies over the plane.
    for r in rows:
        assert float(r["min_dependent_margin"]) == min(float(r[f"margin_{i}"]) for i in dep)
    md = (out / "report.md").read_text()
    assert "lambda_gt_tca_vmax[0]" in md and f"{LAMBDA_MARGIN:.4g}" in md


def test_dependence_through_derived_quantities_and_by_numbers(base):
    from campaigns.sweep import admissibility_grid, condition_dependence, parse_grid

    def dependent(texts, margins=None):
        grid = parse_grid(texts, base)
        m = admissibility_grid(base, grid)[0] if margins is None else margins
        return {i for i, d in condition_dependence(base, [n for n, _ in grid], m).items() if d["dependent"]}

    # t_ca = (1 - k) pi / rho_2 carries rho_2 into lambda_i > t_ca v_max; Delta = delta + v_L_max T_f_bar carries K_f.
    assert "lambda_gt_tca_vmax[1]" in dependent(["rho_2=0.1:5:3"])
    assert "delta_lt_Delta[2]" in dependent(["K_f=1:5:3"])
    assert "delta_lt_Delta[2]" not in dependent(["rho_rdv=1:5:3"])
    # A name proofs does not read (the differentiator's chi) reaches no condition.
    assert dependent(["chi=0:0.1:3"]) == set()
    # A margin that varies over the grid depends on it, whatever the symbols say.
    grid = parse_grid(["chi=0:0.1:3"], base)
    m = dict(admissibility_grid(base, grid)[0])
    m["kappa_gt_0"] = np.array([0.1, 0.2, 0.3])
    assert dependent(["chi=0:0.1:3"], m) == {"kappa_gt_0"}
