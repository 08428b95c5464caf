"""Campaigns count only runs that are solutions of the model (docs/design.md §11).

A stated random subset of runs is checked with ``formation_model.verify_trace``
(``hybrid.check_solution``); a run that fails is left out of every verdict.
"""

import math

import pytest
from scipy.stats import binomtest

from campaigns import jobs
from campaigns.ensemble import check_rate_of, run_ensemble
from campaigns.space import SpaceError
from formation_model import scenario


def _spec(rate, seed=3):
    return jobs.CampaignSpec("ensemble", {}, "sampled", ("seed",), seed, 32, check_rate=rate)


def test_checked_runs_are_a_random_subset_at_the_stated_rate():
    n, rate = 4000, 0.3
    picked = [jobs.checked(_spec(rate), k) for k in range(n)]
    # an exact test of the count against Binomial(n, rate), two-sided at 1e-4
    assert binomtest(sum(picked), n, rate).pvalue > 1e-4
    # a function of (spec, run index) alone: the same for any chunking or order
    assert picked == [jobs.checked(_spec(rate), k) for k in range(n)]
    assert picked[100:200] == [jobs.checked(_spec(rate), k) for k in range(100, 200)]
    # another campaign seed picks another subset
    assert picked != [jobs.checked(_spec(rate, seed=4), k) for k in range(n)]
    assert not any(jobs.checked(_spec(0.0), k) for k in range(100))
    assert all(jobs.checked(_spec(1.0), k) for k in range(100))


@pytest.mark.parametrize("bad", [-0.1, 1.5, math.nan, True])
def test_check_rate_outside_unit_interval_is_refused(bad):
    with pytest.raises(SpaceError, match="--check-rate"):
        check_rate_of(bad, "sampled")


def test_every_run_checked_is_a_solution_and_a_failing_one_is_left_out(tmp_path, monkeypatch):
    base = scenario.load("paper", overrides={"duration": 2.0, "semantics": "sampled"})
    s = run_ensemble(base, runs=4, out=tmp_path / "all", perturb=["seed", "poses=0.1"], workers=1, progress=False,
                     check_rate=1.0)
    chk = s["solution_check"]
    assert chk["rate"] == 1.0 and chk["checked"] == 4 and chk["failed"] == []
    assert chk["worst_residual"] == 0.0        # sampled steps re-derived bit for bit
    assert s["runs_counted"] == 4

    # a check that fails (as it would for a trace that is not a solution) takes the run out
    real = jobs.check_rows

    def fail_run_with_seed_of(traces):
        rows = real(traces)
        for trace, row in zip(traces, rows):
            if trace.params["seed"] == first_seed:
                row["solution_ok"] = False
        return rows
    import csv
    with open(tmp_path / "all" / "runs.csv") as fh:
        first_seed = int(next(csv.DictReader(fh))["seed"])
    monkeypatch.setattr(jobs, "check_rows", fail_run_with_seed_of)
    s2 = run_ensemble(base, runs=4, out=tmp_path / "one", perturb=["seed", "poses=0.1"], workers=1,
                      progress=False, check_rate=1.0)
    assert s2["solution_check"]["failed"] == [0] and s2["solution_failed"] == [0]
    assert s2["runs_counted"] == 3
    finished = next(v for v in s2["verdicts"] if v["id"] == "finished")
    assert finished["runs"] == 3


def test_margin_histogram_of_margins_a_few_ulps_apart(tmp_path):
    # the closest approach at lambda itself (an event) in many runs: margins
    # 0.5 and 0.5 + 1 ulp; numpy refuses 20 bins there, the report crashed
    from campaigns import report
    from campaigns.rows import RowSchema
    rows = [{"m_0_margin": 0.5 + (k % 2) * 1.1102230246251565e-16} for k in range(10)]
    path = report._margin_figure(rows, RowSchema(1, ("m",)), tmp_path)
    assert path is not None and (tmp_path / "margins.png").exists()
