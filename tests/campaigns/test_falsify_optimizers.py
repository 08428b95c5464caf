"""The optimizers on analytic objectives: exact counts, budget, determinism."""

import numpy as np
import pytest

from campaigns.optimizers import OPTIMIZERS, search

# Robustness of a box of half-width 0.05 around C: negative only inside it
# (probability 0.1^2 = 1 % per uniform point in 2-D).
C = np.array([0.8, 0.3])


def box(U):
    r = np.abs(U - C).max(axis=1) - 0.05
    return r, ["ok"] * len(U)


def smooth(U):  # same zero set as a sphere, graded outside: what DE/CMA-ES can descend
    r = np.linalg.norm(U - C, axis=1) - 0.05
    return r, ["ok"] * len(U)


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_stops_at_first_negative_and_counts_exactly(name):
    res = search(name, smooth, 2, 500, np.random.default_rng(3))
    assert res.falsified
    assert res.evaluations == len(res.robustness) == len(res.points)
    assert res.robustness[-1] < 0 and np.all(res.robustness[:-1] >= 0)
    # the recorded robustness is the objective at the recorded point
    np.testing.assert_allclose(res.robustness, np.linalg.norm(res.points - C, axis=1) - 0.05)
    assert res.best_robustness == res.robustness[-1]


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_budget_respected_when_nothing_falsifies(name):
    calls = []

    def never(U):
        calls.append(len(U))
        return np.abs(U - 0.5).sum(axis=1) + 1.0, [None] * len(U)

    res = search(name, never, 3, 37, np.random.default_rng(0))
    assert not res.falsified
    assert res.evaluations == 37 and sum(calls) == 37
    assert res.best_robustness >= 1.0


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_same_seed_same_history(name):
    a = search(name, box, 2, 60, np.random.default_rng(11))
    b = search(name, box, 2, 60, np.random.default_rng(11))
    assert a.evaluations == b.evaluations
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.robustness, b.robustness)


def test_random_search_uses_the_generator_stream():
    # Uniform random search evaluates exactly rng.random((n, d)) in order,
    # whatever the batch size.
    res = search("random", box, 2, 25, np.random.default_rng(5))
    expected = np.random.default_rng(5).random((30, 2))[:res.evaluations]
    np.testing.assert_array_equal(res.points, expected)


def test_bad_arguments():
    with pytest.raises(ValueError, match="optimizer 'nm'"):
        search("nm", box, 2, 10, np.random.default_rng(0))
    with pytest.raises(ValueError, match="budget 0"):
        search("random", box, 2, 0, np.random.default_rng(0))
