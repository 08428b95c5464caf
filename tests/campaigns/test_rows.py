"""The row schema (campaigns.rows): one home of every column name, read by every module that reads a row.

A module that spelled a column itself (``f"{bound}_{i}_margin"``) and got it
wrong would read ``None`` where the run has a value: the statistics, the
reports, the rare-event robustness and the sensitivity outputs are run here
on rows whose every read is recorded, and must read only columns the schema
declares; ``runs.csv`` must be headed by ``schema.columns`` and its rows
must have exactly those keys.
"""

import csv
import math
import pickle

import pytest

from campaigns import stats
from campaigns.ensemble import ensemble_spec, run_ensemble
from campaigns.jobs import SPEC_VERSION, CampaignSpec, run_chunk, upgrade_rows
from campaigns.rows import RowSchema
from formation_model import scenario
from reports import registry

DURATION = 2.0  # s: a few samples of supervision, enough for bounds to apply
PERTURB = ("seed", "poses=0.1", "lambda=0.45:0.55")


class Recording(dict):
    """A row that records every key read from it."""

    def __init__(self, row, seen):
        super().__init__(row)
        self.seen = seen

    def __getitem__(self, key):
        self.seen.add(key)
        return super().__getitem__(key)

    def get(self, key, default=None):
        self.seen.add(key)
        return super().get(key, default)


def _base():
    return scenario.load("paper", overrides={"duration": DURATION, "semantics": "sampled"})


@pytest.fixture(scope="module")
def spec_and_rows():
    spec = ensemble_spec(_base(), semantics="sampled", perturb=PERTURB, seed=4, check_rate=0.5)
    return spec, run_chunk(spec, 0, 6)


def test_layout_is_the_stored_one():
    # SPEC_VERSION 2's layout, spelled out: a store written before the schema reads the same.
    s = RowSchema(1, ("a", "b"), grid=("K_f",), space=("dx_0",), extra=("robustness",))
    assert s.columns == ["run", "seed", "K_f", "dx_0", "status", "solution_ok", "solution_residual",
                         "solution_violations", "final_mode_0", "switches_0", "zeno_0",
                         "a_0_applied", "a_0_holds", "a_0_margin", "b_0_applied", "b_0_holds", "b_0_margin",
                         "min_separation", "wall_time_s", "robustness"]
    assert SPEC_VERSION == 2
    assert RowSchema.of(3).bound_ids == tuple(b.id for b in registry.BOUNDS)


def test_spec_schema_is_built_from_its_followers_grid_and_space():
    spec = ensemble_spec(_base(), perturb=PERTURB)
    assert spec.schema == RowSchema.of(3, (), ["dx_0", "dx_1", "dx_2", "dy_0", "dy_1", "dy_2", "lambda"])
    sweep = CampaignSpec("sweep", scenario.to_raw(_base()), "sampled", ("seed",), 0, 32, (("K_f", (4.0, 5.0)),), 2)
    assert sweep.schema.grid == ("K_f",) and sweep.schema.space == ()


def test_chunk_rows_have_exactly_the_schema_columns(spec_and_rows):
    spec, rows = spec_and_rows
    for row in rows:
        assert sorted(row) == sorted(spec.schema.columns)


def test_statistics_read_only_declared_columns(spec_and_rows):
    spec, rows = spec_and_rows
    seen = set()
    verdicts = stats.verdicts_of([Recording(r, seen) for r in rows], spec.schema, 0.95)
    assert seen <= set(spec.schema.columns), seen - set(spec.schema.columns)
    # every bound of every follower was read (none skipped by a misspelt name), and some applied
    assert {spec.schema.margin(b, i) for b in spec.schema.bound_ids for i in range(3)} <= seen
    assert any(v.applicable for v in verdicts if v.id in spec.schema.bound_ids)


def test_upgrade_derives_applied_from_holds(spec_and_rows):
    spec, rows = spec_and_rows
    b = spec.schema.bound_ids[0]
    old = [{k: v for k, v in r.items() if not k.endswith("_applied") and k != "solution_ok"} for r in rows]
    new = upgrade_rows(old, spec.schema)
    assert [r[spec.schema.applied(b, 0)] for r in new] == [r[spec.schema.applied(b, 0)] for r in rows]
    assert all(r["solution_ok"] is None for r in new)


def test_reports_and_robustness_read_only_declared_columns(spec_and_rows, tmp_path):
    from campaigns.falsify import parse_objective
    from campaigns.rare import robustness_of_row
    from campaigns.report import write_ensemble_report
    from campaigns.sensitivity import _outputs

    spec, rows = spec_and_rows
    seen = set()
    recorded = [Recording(r, seen) for r in rows]
    objective = parse_objective(spec.base, bound="min_separation")
    got = [robustness_of_row(r, objective, spec.schema) for r in recorded]
    margins = [[r[spec.schema.margin("min_separation", i)] for i in range(3)] for r in rows]
    assert got == [min(math.inf if m is None else m for m in ms) for ms in margins] and math.isfinite(min(got))
    assert all(values is not None for name, *_, values, _ in _outputs(recorded, spec.schema)
               if name.startswith("min_separation"))
    summary = {"verdicts": [v.to_dict() for v in stats.verdicts_of(rows, spec.schema, 0.95)], "scenario": "paper",
               "semantics": "sampled", "runs": len(rows), "perturb": list(PERTURB), "seed": 4,
               "interval": "Clopper-Pearson", "interval_confidence": 0.95, "stopping": {"text": "fixed"},
               "hoeffding_runs": 738, "hoeffding_half_width": 0.05, "confidence": 0.95, "runs_per_s": 1.0}
    write_ensemble_report(tmp_path, summary, recorded, spec.schema)
    assert seen <= set(spec.schema.columns), seen - set(spec.schema.columns)
    assert (tmp_path / "figures" / "margins.png").is_file()


def test_runs_csv_header_is_the_schema(tmp_path):
    run_ensemble(_base(), runs=3, out=tmp_path / "e", perturb=PERTURB, seed=2, workers=1, progress=False)
    spec = ensemble_spec(_base(), perturb=PERTURB, seed=2)
    with open(tmp_path / "e" / "runs.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert header == spec.schema.columns


def test_parsed_space_is_the_one_of_the_spec_and_travels_with_it(spec_and_rows):
    spec, rows = spec_and_rows
    # the builder's space (passed) equals the one the spec parses from its fields, and is no part of the key
    loaded = CampaignSpec.from_dict(spec.to_dict())
    assert "space" not in loaded.__dict__ and loaded.space == spec.space
    assert loaded.key() == spec.key() and "parsed_space" not in spec.to_dict()
    # a worker gets the parsed space with the spec (no parse there), and the same rows
    shipped = pickle.loads(pickle.dumps(spec))
    assert "space" in shipped.__dict__
    again = run_chunk(shipped, 0, 6)
    strip = [{k: v for k, v in r.items() if k != "wall_time_s"} for r in rows]
    assert [{k: v for k, v in r.items() if k != "wall_time_s"} for r in again] == strip
