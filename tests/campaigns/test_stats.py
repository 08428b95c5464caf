"""Clopper-Pearson intervals, the Hoeffding run count and the look schedule, against hand values."""

import math

import pytest
from scipy.stats import binom

from campaigns import stats
from campaigns.rows import RowSchema

#: One follower checked against one bound ``b``.
SCHEMA = RowSchema(1, ("b",))


def test_zero_of_29_upper_bound_two_sided_95():
    # Two-sided exact interval: each tail alpha/2 = 0.025.  For k = 0 the
    # upper end solves (1 - p)^n = 0.025: p = 1 - 0.025**(1/29) = 0.11944...
    lo, hi = stats.clopper_pearson(0, 29, 0.95)
    assert lo == 0.0
    assert hi == pytest.approx(1 - 0.025 ** (1 / 29), abs=1e-9)
    assert round(hi, 4) == 0.1194
    # The one-sided 95 % bound (the "rule of three" region) would be smaller.
    assert hi > 1 - 0.05 ** (1 / 29)


def test_all_successes_lower_bound():
    # k = n: lower end solves p^n = alpha/2.
    lo, hi = stats.clopper_pearson(20, 20, 0.9)
    assert hi == 1.0
    assert lo == pytest.approx(0.05 ** (1 / 20), abs=1e-9)


@pytest.mark.parametrize("k,n,conf", [(3, 10, 0.95), (17, 40, 0.99), (1, 5, 0.8)])
def test_interior_ends_are_the_exact_tail_quantiles(k, n, conf):
    # Definition: P(X >= k | p_lo) = alpha/2 and P(X <= k | p_hi) = alpha/2.
    alpha = 1 - conf
    lo, hi = stats.clopper_pearson(k, n, conf)
    assert binom.sf(k - 1, n, lo) == pytest.approx(alpha / 2, rel=1e-6)
    assert binom.cdf(k, n, hi) == pytest.approx(alpha / 2, rel=1e-6)


def test_hoeffding_runs_738_for_005_at_95():
    # ln(2/0.05) / (2 * 0.05**2) = 3.68888 / 0.005 = 737.78 -> 738.
    assert stats.hoeffding_runs(0.05, 0.95) == 738
    assert stats.hoeffding_runs(0.01, 0.99) == math.ceil(math.log(200) / (2 * 1e-4))


def test_look_schedule_doubles_and_ends_at_max():
    # Fixed by the maximum alone (not by the chunk size the runs are computed in).
    assert stats.look_schedule(1000) == [32, 64, 128, 256, 512, 1000]
    assert stats.look_schedule(100) == [32, 64, 100]
    assert stats.look_schedule(64) == [32, 64]
    assert stats.look_schedule(10) == [10]


def test_verdicts_count_rows():
    rows = [{"run": k, "status": "finished" if k % 3 else "zeno", "zeno_0": "none", "final_mode_0": "following",
             "b_0_holds": [True, False, None][k % 3], "b_0_margin": [0.5, -0.25, None][k % 3],
             "min_separation": 1.0, "switches_0": 1} for k in range(9)]
    vs = {(v.id, v.robot): v for v in stats.verdicts_of(rows, SCHEMA, 0.95)}
    b = vs[("b", "follower[0]")]
    # Applied in 6 of 9 runs (the 3 others are not counted), held in 3 of them.
    assert (b.holds, b.runs, b.applicable) == (3, 9, 6)
    assert b.worst_margin == -0.25 and b.worst_run == 1
    assert b.ci == pytest.approx(stats.clopper_pearson(3, 6, 0.95))
    assert vs[("finished", None)].holds == 6


def _rows(n, holds, applied=None, **extra):
    """``n`` hand-made rows of one follower and one bound ``b``."""
    out = []
    for k in range(n):
        r = {"run": k, "status": "finished", "zeno_0": "none", "final_mode_0": "following",
             "b_0_holds": holds[k], "b_0_margin": None if holds[k] is None else (0.5 if holds[k] else -0.5),
             "min_separation": 1.0, "switches_0": 1, "solution_ok": None}
        if applied is not None:
            r["b_0_applied"] = applied[k]
        r.update({key: v[k] for key, v in extra.items()})
        out.append(r)
    return out


def test_a_bound_applied_in_no_run_is_not_evaluable():
    rows = _rows(10, [None] * 10, [False] * 10)
    vs = {(v.id, v.robot): v for v in stats.verdicts_of(rows, SCHEMA, 0.95)}
    b = vs[("b", "follower[0]")]
    assert (b.holds, b.applicable, b.runs) == (0, 0, 10)
    assert b.fraction is None and b.ci is None and not b.evaluable
    d = b.to_dict()
    assert d["fraction"] is None and d["ci"] is None and d["applicable"] == 0 and d["evaluable"] is False
    # Run-wide and per-follower verdicts that apply to every run: applicable = runs.
    for key in [("zeno_none", "follower[0]"), ("final_following", "follower[0]"), ("finished", None),
                ("no_contact", None)]:
        assert vs[key].applicable == vs[key].runs == 10 and vs[key].evaluable


def test_applied_in_7_held_in_5_is_5_of_7_with_the_exact_interval():
    from scipy.stats import binomtest

    holds = [True] * 5 + [False] * 2 + [None] * 3
    rows = _rows(10, holds, [h is not None for h in holds])
    (b,) = [v for v in stats.verdicts_of(rows, SCHEMA, 0.95) if v.id == "b"]
    assert (b.holds, b.applicable, b.runs) == (5, 7, 10)
    assert b.fraction == 5 / 7
    ci = binomtest(5, 7).proportion_ci(confidence_level=0.95, method="exact")
    assert b.ci == (ci.low, ci.high)
    # An old row without the _applied column: applied is derived from holds (not None).
    assert stats.verdicts_of(_rows(10, holds), SCHEMA, 0.95)[0] == b


def test_applied_and_holds_must_agree():
    rows = _rows(2, [True, None], [True, True])
    with pytest.raises(ValueError, match=r"run 1: b_0_applied"):
        stats.verdicts_of(rows, SCHEMA, 0.95)


def test_runs_whose_solution_failed_are_excluded_and_listed():
    holds = [True, False, True, False, None, True]
    rows = _rows(6, holds, [h is not None for h in holds],
                 solution_ok=[True, False, None, False, True, True],
                 status=["finished", "zeno", "finished", "finished", "finished", "finished"])
    assert stats.solution_failed(rows) == [1, 3]
    vs = {(v.id, v.robot): v for v in stats.verdicts_of(rows, SCHEMA, 0.95)}
    b = vs[("b", "follower[0]")]
    # Runs 0, 2, 4, 5 are counted; b applied in 0, 2, 5 and held in all three.
    assert (b.holds, b.applicable, b.runs) == (3, 3, 4)
    assert b.worst_margin == 0.5
    assert vs[("finished", None)].holds == vs[("finished", None)].runs == 4  # run 1 (zeno) not counted


def test_all_runs_failed_leaves_every_verdict_not_evaluable():
    rows = _rows(3, [True] * 3, [True] * 3, solution_ok=[False] * 3)
    vs = stats.verdicts_of(rows, SCHEMA, 0.95)
    assert all(v.runs == 0 and v.applicable == 0 and v.fraction is None and v.ci is None for v in vs)


def test_sequential_stop_ignores_not_evaluable_verdicts():
    rows = _rows(40, [None] * 40, [False] * 40)
    vs = stats.verdicts_of(rows, SCHEMA, 0.95)
    assert stats.narrow_enough(vs, 0.1)
    assert not stats.narrow_enough(vs, 0.01)
