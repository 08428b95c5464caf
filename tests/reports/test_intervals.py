"""Mode intervals from a per-sample mode array (hybrid time with repeated jump instants)."""

import numpy as np
import pytest

from reports.intervals import activation_times, mode_intervals


def test_intervals_with_jumps():
    # rendezvous on [0, 1], jump at 1 to following until 2.5, jump to
    # avoidance, back to following at 3, following until the end (4).
    t = np.array([0.0, 0.5, 1.0, 1.0, 2.0, 2.5, 2.5, 3.0, 3.0, 4.0])
    m = np.array(["r", "r", "r", "f", "f", "f", "a", "a", "f", "f"])
    f = mode_intervals(t, m, "f")
    assert [iv.as_tuple() for iv in f] == [(1.0, 2.5), (3.0, 4.0)]
    assert [(iv.first, iv.last) for iv in f] == [(3, 5), (8, 9)]
    assert [iv.closed for iv in f] == [True, False]
    a = mode_intervals(t, m, "a")
    assert [iv.as_tuple() for iv in a] == [(2.5, 3.0)]
    assert activation_times(t, m, "r").tolist() == [0.0]
    assert mode_intervals(t, m, "x") == []


def test_mode_visited_at_one_instant():
    t = np.array([0.0, 1.0, 1.0, 1.0, 2.0])
    m = np.array([2, 2, 3, 1, 1])
    iv = mode_intervals(t, m, 3)
    assert len(iv) == 1 and iv[0].start == iv[0].end == 1.0


def test_bad_input():
    with pytest.raises(ValueError):
        mode_intervals([0.0, 1.0], ["a"], "a")
    with pytest.raises(ValueError):
        mode_intervals([1.0, 0.0], ["a", "a"], "a")
