"""The solution check of a sampled formation trace (rule 4 of hybrid.verify, residuals taken at once):
a run passes bit for bit, and a segment moved by 1e-3 or a single wrong sample is found where it is."""

import copy

import numpy as np
import pytest

import formation_model as fm


@pytest.fixture(scope="module")
def trace():
    sc = fm.scenario.load("paper", overrides={"duration": 8.0})
    return fm.simulate_scenario(sc, semantics="sampled")


def _altered(trace, change):
    tr = copy.deepcopy(trace)
    x = np.array(tr.x)
    change(x)
    tr.x = x
    return tr


def test_the_run_is_a_solution_with_residual_zero(trace):
    check = fm.verify_trace(trace)
    assert check.ok and check.worst_residual == 0.0, check.message


def test_a_segment_moved_by_1e3_fails_from_its_first_sample(trace):
    t = np.asarray(trace.t)
    a, b = np.searchsorted(t, 3.0), np.searchsorted(t, 4.0)

    def move(x):
        x[a:b, 1] += 1e-3
    check = fm.verify_trace(_altered(trace, move))
    assert not check.ok and check.counts["zoh"] > 0
    zoh = [v for v in check.violations if v.kind == "zoh"]
    assert zoh[0].t == t[a] and all(t[a] <= v.t <= t[b] for v in zoh)


def test_one_wrong_sample_is_the_one_flagged(trace):
    k = 400  # a regular sample: the step into it and the step out of it differ
    assert trace.t[k] != trace.t[k - 1] and trace.t[k + 1] != trace.t[k]

    def wrong(x):
        x[k, 2 * 3 + 1] += 1e-9
    check = fm.verify_trace(_altered(trace, wrong))
    assert not check.ok
    assert [v.t for v in check.violations if v.kind == "zoh"] == [trace.t[k], trace.t[k + 1]]
    assert "x[7]" in check.violations[0].detail and check.violations[0].agent == "follower[1]"
