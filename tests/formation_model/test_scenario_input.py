"""Bad and borderline scenario input (issue 11): one clear ScenarioError, or a warning."""

import pytest

from formation_model import scenario
from formation_model.scenario import COINCIDENT_FRACTION, ScenarioError


def test_decimal_boundaries_are_not_refused_by_round_off():
    # range of chi sin t + 0.1 U is [-0.2, 0.3]: exactly the box in decimal
    sc = scenario.load("paper", {"chi": 0.2, "d_min": -0.2, "d_max": 0.3})
    assert sc.params["chi"] == 0.2
    with pytest.raises(ScenarioError) as info:        # 0.01 beyond: a real violation
        scenario.load("paper", {"chi": 0.2, "d_min": -0.2, "d_max": 0.29})
    assert info.value.field == "params.rand_amp"
    # a leader speed 0.1 + 0.2 (one ulp above 0.3) against v_L_max = 0.3
    sc = scenario.from_dict({"base": "paper", "params": {"v_L_max": 0.3},
                             "leader": {"segments": [[10.0, 0.1 + 0.2, 0.0]]}})
    assert sc.leader.v_max == 0.1 + 0.2 > 0.3


def test_all_unknown_keys_reported_at_once(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('base = "paper"\ncolour = "red"\nsize = 3\n[params]\nKf = 1.0\nrhof = 2.0\nK_f = 3.0\n')
    with pytest.raises(ScenarioError) as info:
        scenario.load(path)
    # every unknown key of every table at once (issue 17)
    assert info.value.field == "colour, size, params.Kf, params.rhof"
    path.write_text('base = "paper"\n[params]\nKf = 1.0\nrhof = 2.0\nK_f = 3.0\n')
    with pytest.raises(ScenarioError) as info:
        scenario.load(path)
    assert info.value.field == "params.Kf, params.rhof" and "known:" in info.value.rule


def test_without_base_the_usual_start_is_named(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("seed = 1\n")
    with pytest.raises(ScenarioError) as info:
        scenario.load(path)
    assert 'base = "paper"' in str(info.value)


def test_binary_file_and_folder_are_one_line_errors(tmp_path):
    binary = tmp_path / "trace.npz"
    binary.write_bytes(b"PK\x03\x04\xff\xfe\x00\x80" * 20)
    for source, word in ((binary, "not a TOML file"), (tmp_path, "folder")):
        with pytest.raises(ScenarioError) as info:
            scenario.load(source)
        assert info.value.field == "scenario" and word in info.value.rule
        assert "\n" not in str(info.value)


def test_coincidence_threshold_is_a_fraction_of_lambda():
    # paper lambda = 0.5 m, so robots closer than 1e-3 * 0.5 = 0.5 mm are one point
    base = scenario.load("paper").robots
    near = base.copy()
    near[1, :2] = near[0, :2] + [1e-7, 0.0]
    with pytest.raises(ScenarioError) as info:
        scenario.load("paper", {"robots": near.tolist()})
    assert info.value.field == "robots[1]" and "on top of robots[0]" in info.value.rule
    assert COINCIDENT_FRACTION * 0.5 == pytest.approx(5e-4)
    near[1, :2] = base[0, :2] + [6e-4, 0.0]          # just above 0.5 mm: accepted, warned
    sc = scenario.load("paper", {"robots": near.tolist()})
    assert any("robots[1] starts 0.0006 m from robots[0]" in w for w in sc.warnings)


def test_starting_within_lambda_is_warned_not_refused():
    sc = scenario.load("paper")
    assert sc.warnings == [] and sc.record()["warnings"] == []
    robots = sc.robots.copy()
    robots[2, :2] = [4.86 + 0.3, 2.28]               # 0.3 m from obstacles[0], lambda = 0.5
    sc = scenario.load("paper", {"robots": robots.tolist()})
    assert sc.warnings == ["obstacles[0] starts 0.3 m from robots[2], within lambda = 0.5 m "
                           "(the run starts in avoidance)"]
    assert sc.record()["warnings"] == sc.warnings


def test_obstacle_on_the_leaders_path_is_warned():
    # paper leader: east along y = 0 at 0.3 m/s for the first 10 s, so it passes (1.5, 0) at t = 5 s
    sc = scenario.load("paper", {"obstacles": [[1.5, 0.001], [4.86, 2.28]]})
    assert len(sc.warnings) == 1
    w = sc.warnings[0]
    assert w.startswith("obstacles[0] lies 0.001 m from the leader's path at t = 5")


@pytest.mark.parametrize("name, value", [("solver.rtol", 10.0), ("solver.rtol", 1e-20),
                                          ("solver.atol", 0.5), ("solver.atol", 0.0),
                                          ("solver.surface_tol", 1.0), ("solver.surface_tol", -0.01)])
def test_solver_options_outside_sane_ranges_are_refused(name, value):
    with pytest.raises(ScenarioError) as info:
        scenario.load("paper", {name: value})
    assert info.value.field == name and "must satisfy" in info.value.rule


def test_validate_record_rebuilds_the_scenario_and_names_missing_keys():
    sc = scenario.load("paper", {"semantics": "sampled"})
    rec = sc.record()
    back = scenario.validate_record(rec)
    assert back.record() == rec
    del rec["meeting_band"], rec["solver"]
    with pytest.raises(ScenarioError) as info:
        scenario.validate_record(rec)
    assert info.value.field == "record.meeting_band, record.solver"
    rec = sc.record()
    rec["lambda"] = [0.5, -1.0, 0.5]
    with pytest.raises(ScenarioError) as info:
        scenario.validate_record(rec)
    assert info.value.field == "params.lambda[1]"
    rec = sc.record()
    del rec["semantics"]                              # older records: the trace says it
    assert scenario.validate_record(rec, semantics="sampled").semantics == "sampled"
    with pytest.raises(ScenarioError) as info:
        scenario.validate_record(rec)
    assert info.value.field == "record.semantics"


def test_two_names_for_one_entry_are_refused():
    with pytest.raises(ScenarioError) as info:
        scenario.load("paper", {"denominator": "literal", "variants.denominator": "corrected"})
    assert info.value.field == "variants.denominator" and "denominator" in info.value.rule
    with pytest.raises(ScenarioError) as info:
        scenario.load("paper", {"K_f": 1.0, "params.K_f": 2.0})
    assert info.value.field == "params.K_f"
