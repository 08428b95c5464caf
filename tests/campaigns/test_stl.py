"""STL robustness on hand-made traces against values computed by hand."""

import numpy as np
import pytest

from campaigns.stl import SpecError, compile_requirement, resample_uniform, signal_names

# One follower: the signals z1_0, clearance_0, ... exist; x and y below are
# stand-ins taken from them.
X = [3.0, 2.0, 5.0, 0.5, 4.0]      # z1_0
Y = [1.0, 3.0, 0.0, 2.5, 1.0]      # clearance_0
T = [0.0, 1.0, 2.0, 3.0, 4.0]


def rob(formula, t=T, x=X, y=Y, dt=1.0):
    req = compile_requirement(formula, 1, dt)
    return req.robustness(t, {"z1_0": x, "clearance_0": y})


@pytest.mark.parametrize("formula, expected", [
    ("always(z1_0 >= 1)", 0.5 - 1),                        # min x - 1
    ("eventually(z1_0 >= 1)", 5 - 1),                      # max x - 1
    ("always[0:2](z1_0 >= 1)", 2 - 1),                     # min(3, 2, 5) - 1
    ("eventually[1:3](z1_0 >= 4)", 5 - 4),                 # max(2, 5, 0.5) - 4
    ("always[2:4](z1_0 <= 4.5)", 4.5 - 5),                 # 4.5 - max(5, 0.5, 4)
    ("not(always(z1_0 >= 1))", 0.5),                       # -(0.5 - 1)
    ("(z1_0 >= 1) and (clearance_0 <= 2)", min(3 - 1, 2 - 1)),
    ("(z1_0 >= 4) or (clearance_0 <= 0)", max(3 - 4, 0 - 1)),
    ("always((z1_0 >= 1) or (clearance_0 >= 2))", min(2, 2, 4, 0.5, 3)),
])
def test_robustness_hand_values(formula, expected):
    assert rob(formula) == pytest.approx(expected, abs=1e-12)


def test_time_bounds_are_seconds_whatever_the_sampling_period():
    # x(t) = t on [0, 2]: eventually[0:1](x >= 2) = max_{t <= 1} t - 2 = -1 and
    # always[0:0.5](x <= 0.3) = 0.3 - 0.5 = -0.2, at 0.01 s and at 0.1 s.
    # Counting samples instead (rtamt's default) would give -1.99 at 0.01 s.
    for dt in (0.01, 0.1):
        t = np.arange(int(round(2 / dt)) + 1) * dt
        for formula, expected in (("eventually[0:1](z1_0 >= 2)", -1.0), ("always[0:0.5](z1_0 <= 0.3)", -0.2)):
            req = compile_requirement(formula, 1, dt)
            assert req.robustness(t, {"z1_0": t}) == pytest.approx(expected, abs=1e-9), (dt, formula)


def test_malformed_formula_refused_with_signal_list():
    with pytest.raises(SpecError) as info:
        compile_requirement("always(z1_0 >= ", 2, 0.01)
    msg = str(info.value)
    assert "Syntax" in msg and "clearance_1" in msg and "mode_0" in msg


def test_unknown_signal_refused_with_signal_list():
    with pytest.raises(SpecError) as info:
        compile_requirement("always(speed_0 <= 1)", 1, 0.01)
    assert "unknown signal 'speed_0'" in str(info.value)
    assert set(info.value.signals) == set(signal_names(1))


def test_time_bound_not_multiple_of_period_refused():
    with pytest.raises(SpecError, match="multiple of the sampling period"):
        compile_requirement("eventually[0:0.015](z1_0 >= 1)", 1, 0.01)


def test_only_used_signals_are_kept():
    req = compile_requirement("always(z1_0 <= 3) and eventually(t >= 1)", 2, 0.01)
    assert set(req.variables) == {"z1_0", "t"}


def test_resample_takes_value_after_jumps():
    # Jump at 0.01 (two samples), an event sample at 0.025 between grid points.
    t = [0.0, 0.01, 0.01, 0.02, 0.025, 0.03]
    grid, idx = resample_uniform(t, 0.01)
    np.testing.assert_allclose(grid, [0.0, 0.01, 0.02, 0.03])
    assert idx.tolist() == [0, 2, 3, 5]


def test_trace_signals_of_a_sampled_run_sit_on_the_grid_after_jumps():
    from campaigns.stl import trace_signals
    from formation_model import scenario, signals, simulate_scenario

    # The first switches of the paper run come at 10.61 s.
    trace = simulate_scenario(scenario.load("paper", overrides={"duration": 11.0}), semantics="sampled")
    t = np.asarray(trace.t)
    assert np.any(np.diff(t) == 0)            # the run has jumps (two samples at one instant)
    grid, values = trace_signals(trace)
    np.testing.assert_allclose(grid, 0.01 * np.arange(1101), atol=1e-12)
    sig = signals(trace)
    _, idx = resample_uniform(t, 0.01)
    np.testing.assert_allclose(t[idx], grid, atol=1e-9)
    assert np.all((idx == len(t) - 1) | (t[np.minimum(idx + 1, len(t) - 1)] > t[idx]))  # last of duplicates
    np.testing.assert_array_equal(values["clearance_2"], sig["clearance"][idx, 2])
    names = {0.0: "following", 1.0: "rendezvous", 2.0: "avoidance"}
    assert [names[v] for v in values["mode_1"]] == list(sig["mode"][idx, 1])
