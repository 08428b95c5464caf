"""Clopper-Pearson intervals, the Hoeffding run count and the look schedule, against hand values."""

import math

import pytest
from scipy.stats import binom

from campaigns import stats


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
    sizes = stats.look_schedule(1000, 4)
    assert sizes == [32, 64, 128, 256, 512, 1000]
    assert stats.look_schedule(10, 4) == [10]
    # Looks are whole chunks (chunk 5: 32 -> 35).
    assert stats.look_schedule(100, 5)[0] == 35


def test_verdicts_count_rows():
    rows = [{"run": k, "status": "finished" if k % 3 else "zeno", "zeno_0": "none", "final_mode_0": "following",
             "b_0_holds": [True, False, None][k % 3], "b_0_margin": [0.5, -0.25, None][k % 3],
             "min_separation": 1.0, "switches_0": 1} for k in range(9)]
    vs = {(v.id, v.robot): v for v in stats.verdicts_of(rows, 1, ["b"], 0.95)}
    b = vs[("b", "follower[0]")]
    # 3 violations out of 9; the 3 runs where it never applied count as holding.
    assert (b.holds, b.runs, b.applied) == (6, 9, 6)
    assert b.worst_margin == -0.25 and b.worst_run == 1
    assert b.ci == pytest.approx(stats.clopper_pearson(6, 9, 0.95))
    assert vs[("finished", None)].holds == 6
