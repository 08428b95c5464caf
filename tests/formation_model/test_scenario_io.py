"""Writing scenarios back (to_toml / dump), perturbing them (with_overrides),
and the disturbance control points of issue 10."""

import math

import numpy as np
import pytest

from formation_model import scenario
from formation_model.disturbance import Disturbance, points_range
from formation_model.scenario import ScenarioError


def _points(n, K, lo, hi, seed=1):
    return np.random.default_rng(seed).uniform(lo, hi, (n, 2, K))


def _equal_records(a, b):
    assert a.keys() == b.keys()
    for key in a:
        assert a[key] == b[key], key  # exact: floats must round-trip bit for bit


def test_paper_round_trips_through_toml(tmp_path):
    sc = scenario.load("paper", {"semantics": "sampled", "seed": 4, "denominator": "corrected"})
    path = scenario.dump(sc, tmp_path / "run.toml")
    back = scenario.load(path)
    _equal_records(sc.record(), back.record())
    assert back.semantics == "sampled" and back.seed == 4 and back.name == "paper"


def test_round_trip_keeps_awkward_floats_points_and_random_placement(tmp_path):
    # 0.1 + 0.2 and 1/3 have no short decimal form; the random placement and the
    # waypoint leader are written out as what they produced.
    raw = {"base": "paper", "name": "odd \"name\" é",
           "params": {"K_f": 0.1 + 0.2, "delta": [1 / 3, 1.0, 1.2]},
           "robots": {"random": 3, "placement_seed": 5},
           "leader": {"waypoints": [[0, 0], [3, 0], [3, 4]], "speed": 0.3, "turn_rate": 0.2},
           "disturbance": {"points": _points(3, 7, 0.0, 0.1).tolist()}}
    sc = scenario.from_dict(raw)
    (tmp_path / "s.toml").write_text(scenario.to_toml(sc))
    back = scenario.load(tmp_path / "s.toml")
    _equal_records(sc.record(), back.record())
    assert back.params["K_f"] == 0.1 + 0.2 and back.name == "odd \"name\" é"
    assert np.array_equal(back.disturbance_points, sc.disturbance_points)


def test_with_overrides_validates_like_a_scenario():
    sc = scenario.load("paper")
    moved = scenario.with_overrides(sc, {"robots": (sc.robots + 0.05).tolist(), "K_f": 4.0})
    assert np.allclose(moved.robots, sc.robots + 0.05) and moved.params["K_f"] == 4.0
    assert sc.params["K_f"] == 5.0  # the base is not touched
    with pytest.raises(ScenarioError) as info:
        scenario.with_overrides(sc, {"d_min": -1.5})
    assert info.value.field == "params.d_min"


def test_points_replace_the_random_part_by_hand_values():
    # paper: chi = 0.1, d_min = -0.1, d_max = 0.2, so points lie in [0, 0.1];
    # K = 4 over 60 s: value m holds on [15 m, 15 (m + 1)) s.
    pts = _points(3, 4, 0.0, 0.1)
    sc = scenario.load("paper", {"disturbance.points": pts.tolist()})
    d = Disturbance.from_record(sc.record())
    for t, m in ((0.0, 0), (14.9, 0), (15.0, 1), (31.0, 2), (59.99, 3), (60.0, 3), (75.0, 3)):
        expect = 0.1 * math.sin(t) + pts[:, :, m].T  # (channel, follower)
        assert np.array_equal(d(t), expect), t
    assert np.array_equal(d.held, pts.transpose(2, 1, 0)) and d.hold == 15.0
    ts = np.array([1.0, 16.0, 46.0])
    assert np.array_equal(d.at(ts), np.stack([d(t) for t in ts]))


def test_without_points_the_seeded_model_is_unchanged():
    sc = scenario.load("paper")
    assert sc.record()["disturbance"] == {"points": None}
    a = Disturbance.from_record(sc.record())
    b = Disturbance(3, 0.1, 0.1, 0.1, 60.0, 0)
    assert np.array_equal(a.table, b.table) and a.hold == 0.1
    # independent: U of the first hold interval drawn directly from the generator
    u = np.random.default_rng(0).random((601, 2, 3))
    assert np.array_equal(a(0.05), 0.1 * u[0] + 0.1 * math.sin(0.05))


def test_points_range_by_hand():
    assert points_range(0.1, -0.1, 0.2) == (0.0, pytest.approx(0.1))
    assert points_range(-0.05, -0.3, 0.2) == (pytest.approx(-0.25), pytest.approx(0.15))


@pytest.mark.parametrize("points, field", [
    (np.full((3, 2, 2), 0.15), "disturbance.points[0][0][0]"),   # 0.1 + 0.15 > d_max = 0.2
    (np.full((3, 2, 2), -0.01), "disturbance.points[0][0][0]"),  # -0.1 - 0.01 < d_min
    (np.zeros((2, 2, 2)), "disturbance.points"),                 # wrong follower count
    (np.zeros((3, 2, 0)), "disturbance.points"),                 # K = 0
    (np.full((3, 2, 2), np.nan), "disturbance.points"),
])
def test_bad_points_are_refused_with_field(points, field):
    with pytest.raises(ScenarioError) as info:
        scenario.load("paper", {"disturbance.points": points.tolist()})
    assert info.value.field == field


def test_points_replace_the_rand_amp_rule():
    # rand_amp = 0.15 alone reaches 0.25 > d_max = 0.2 and is refused; with points it is unused.
    with pytest.raises(ScenarioError):
        scenario.load("paper", {"rand_amp": 0.15})
    sc = scenario.load("paper", {"rand_amp": 0.15, "disturbance.points": np.zeros((3, 2, 1)).tolist()})
    assert sc.disturbance_points.shape == (3, 2, 1)


def test_unknown_disturbance_key_is_refused():
    with pytest.raises(ScenarioError) as info:
        scenario.from_dict({"base": "paper", "disturbance": {"pionts": []}})
    assert info.value.field == "disturbance.pionts"


def test_a_run_with_points_replays_bit_for_bit_from_its_toml(tmp_path):
    # 2 s sampled run: the points reach the plant (the run differs from the seeded one) and the
    # exported scenario reproduces it exactly
    from formation_model import simulate_scenario
    base = {"semantics": "sampled", "duration": 2.0}
    pts = _points(3, 5, 0.0, 0.1, seed=3)
    sc = scenario.load("paper", {**base, "disturbance.points": pts.tolist()})
    back = scenario.load(scenario.dump(sc, tmp_path / "run.toml"))
    a, b = simulate_scenario(sc), simulate_scenario(back)
    seeded = simulate_scenario(scenario.load("paper", base))
    assert np.array_equal(a.t, b.t) and np.array_equal(a.x, b.x)
    assert np.array_equal(a.t, seeded.t)            # same sampling grid, different disturbance
    assert not np.array_equal(a.x, seeded.x)
    assert a.params["disturbance"]["points"] == pts.tolist()
