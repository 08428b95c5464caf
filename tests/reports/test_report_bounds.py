"""Bound checker core on synthetic arrays with hand-computed answers."""

import math

import numpy as np
import pytest

from reports.bounds import check_deadline, check_parameter, check_upper_bound, interval_mask
from reports.intervals import ModeInterval


def test_constant_bound_holds_with_margin():
    t = np.array([0.0, 1.0, 2.0, 3.0])
    v = np.array([0.1, 0.4, 0.2, 0.9])
    r = check_upper_bound(t, v, 1.0, [(0.0, 2.0)])
    assert r.holds is True
    # worst sample inside [0, 2] is v = 0.4 at t = 1: margin 1 - 0.4
    assert r.margin == pytest.approx(0.6)
    assert r.worst_t == 1.0
    assert r.first_violation_t is None
    assert (r.applies_from, r.applies_to) == (0.0, 2.0)
    assert r.n_checked == 3


def test_violation_outside_interval_is_ignored_inside_is_reported():
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    v = np.array([5.0, 0.5, 1.5, 2.5, 0.0])
    # t=0 violates but is outside; inside [1, 4] the first v > 1 is at t=2.
    r = check_upper_bound(t, v, 1.0, [(1.0, 4.0)])
    assert r.holds is False
    assert r.first_violation_t == 2.0
    assert r.margin == pytest.approx(1.0 - 2.5)
    assert r.worst_t == 3.0


def test_jump_instant_samples_both_checked():
    # A jump at t = 1 stores two samples; the value just after the jump
    # violates and must be caught even though the time repeats.
    t = np.array([0.0, 1.0, 1.0, 2.0])
    v = np.array([0.0, 0.5, 1.2, 0.5])
    r = check_upper_bound(t, v, 1.0, [(0.0, 1.0)])
    assert r.holds is False
    assert r.first_violation_t == 1.0
    assert r.margin == pytest.approx(-0.2)
    assert r.n_checked == 3


def test_tolerance_on_equality_at_switch():
    t = np.array([0.0, 1.0])
    v = np.array([0.5, 1.0 + 5e-10])
    assert check_upper_bound(t, v, 1.0, [(0.0, 1.0)]).holds is True
    assert check_upper_bound(t, v, 1.0, [(0.0, 1.0)], atol=0.0).holds is False


def test_envelope_per_activation():
    # Envelope |e0| - 1*(t - t0), clipped at 0, restarted at each activation
    # with e0 the signal's value there (the eq. 20 shape with rho_2 = 1).
    t = np.arange(0.0, 6.01, 0.5)
    v = np.full(t.shape, 0.0)
    v[t <= 2.0] = np.maximum(2.0 - t[t <= 2.0], 0.0)  # exactly on the envelope
    v[(t >= 4.0)] = 1.0  # second activation at t = 4 with e0 = 1, never decays
    ivs = [ModeInterval(0.0, 2.0, 0, 4, True), ModeInterval(4.0, 6.0, 8, 12, False)]

    def env(ts, iv):
        e0 = v[iv.first]
        return np.maximum(e0 - (ts - iv.start), 0.0)

    r = check_upper_bound(t, v, env, ivs)
    assert r.holds is False
    # second interval: envelope 1 - 0.5 = 0.5 at t = 4.5, value 1: first violation at 4.5
    assert r.first_violation_t == 4.5
    # worst margin at t = 5, 5.5, 6 where the envelope is 0 and value 1
    assert r.margin == pytest.approx(-1.0)
    assert r.worst_t == 5.0
    assert (r.applies_from, r.applies_to) == (0.0, 6.0)


def test_no_interval_means_not_applicable():
    r = check_upper_bound([0.0, 1.0], [0.0, 0.0], 1.0, [])
    assert r.holds is None and r.margin is None and r.n_checked == 0
    assert r.to_dict()["margin"] is None


def test_nan_value_is_violation():
    r = check_upper_bound([0.0, 1.0], [0.0, np.nan], 1.0, [(0.0, 1.0)])
    assert r.holds is False and r.first_violation_t == 1.0


def test_infinite_bound_is_satisfied_and_serialised_as_null():
    r = check_upper_bound([0.0, 1.0], [3.0, 4.0], np.inf, [(0.0, 1.0)])
    assert r.holds is True
    assert r.to_dict()["margin"] is None


def test_interval_mask():
    t = np.array([0.0, 0.5, 1.0, 1.0, 2.0, 3.0])
    m = interval_mask(t, [(0.5, 1.0), (3.0, 3.0)])
    assert m.tolist() == [False, True, True, True, False, True]


def test_deadline_reached_in_time_late_and_undecided():
    t = np.arange(0.0, 10.01, 1.0)
    reached = np.zeros(t.shape, bool)
    reached[3] = True  # reached at t = 3
    reached[9] = True  # reached at t = 9
    ivs = [(1.0, 3.0), (5.0, 9.0), (10.0, 10.0)]
    # deadlines: 1 + 2.5 = 3.5 (reached 3 -> +0.5); 5 + 2 = 7 (reached 9 -> -2);
    # third interval ends at its start, before 10 + 1: undecided
    r = check_deadline(t, reached, ivs, [2.5, 2.0, 1.0])
    assert r.holds is False
    assert r.margin == pytest.approx(-2.0)
    assert r.first_violation_t == 8.0  # first sample after the deadline 7
    assert r.n_checked == 2
    assert "1 interval" in r.detail


def test_deadline_not_reached_before_end_past_deadline():
    t = np.arange(0.0, 5.01, 1.0)
    r = check_deadline(t, np.zeros(t.shape, bool), [(0.0, 5.0)], 2.0)
    assert r.holds is False
    assert r.margin == pytest.approx(2.0 - 5.0)
    assert r.first_violation_t == 3.0


def test_parameter_condition():
    # lambda = 1, t_ca * v_max = (1 - 0.9) * pi / 0.1 * 2 = 2 pi
    r = check_parameter(1.0, (1 - 0.9) * math.pi / 0.1 * 2, 0.0, 10.0)
    assert r.holds is False
    assert r.margin == pytest.approx(1.0 - 2 * math.pi)
    assert check_parameter(7.0, 2 * math.pi, 0.0, 10.0).holds is True


def test_shape_mismatch_refused():
    with pytest.raises(ValueError):
        check_upper_bound([0.0, 1.0], [0.0], 1.0, [(0, 1)])
