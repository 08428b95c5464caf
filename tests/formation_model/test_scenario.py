"""Scenario loading and validation: every rule refused with its field named."""

import textwrap

import pytest

from formation_model import scenario
from formation_model.scenario import ScenarioError, T_f_bar, parse_override


def test_paper_loads_with_section_4_values():
    sc = scenario.load("paper")
    p = sc.params
    assert sc.n_followers == 3 and p["n_followers"] == 3  # N = 4 robots with the leader
    assert (p["t_s"], p["v_L_max"], p["v_max"], p["K_f"], p["rho_f"]) == (0.01, 0.5, 2.0, 5.0, 0.01)
    assert (p["rho_1"], p["rho_rdv"], p["rho_2"], p["rand_amp"]) == (2.0, 0.1, 0.1, 0.1)
    assert all(0.7 < d < 0.9 + 0.1 * 4 for d in p["delta"])
    assert abs(p["chi"]) <= 0.5
    assert sc.leader.v_max <= p["v_L_max"] and sc.leader.v_min >= 0.0


def test_delta_defaults_to_paper_formula():
    sc = scenario.load("paper")
    tf = 1.0 / 5.0 * __import__("math").log(1.0 + 5.0 * __import__("math").pi / 0.01)
    assert T_f_bar(5.0, 0.01) == pytest.approx(tf, rel=1e-12)
    assert sc.Delta() == pytest.approx([d + 0.5 * tf for d in (0.8, 1.0, 1.2)], rel=1e-12)
    assert "Delta" not in sc.params  # absent stays absent; the record resolves it
    assert sc.record()["Delta"] == pytest.approx(sc.Delta())


@pytest.mark.parametrize("overrides, field", [
    ({"d_min": -1.0}, "params.d_min"),
    ({"d_min": -1.5}, "params.d_min"),
    ({"lambda": [0.5, -0.1, 0.5]}, "params.lambda[1]"),     # a negative radius
    ({"Delta": [0.8, 0.0, 1.5]}, "params.Delta[1]"),
    ({"K_f": -1.0}, "params.K_f"),                         # T_f_bar undefined, Delta not given
    ({"v_max": 0.0}, "params.v_max"),
    ({"v_L_max": -0.5}, "params.v_L_max"),
    ({"eta_bar": -0.01}, "params.eta_bar"),
    ({"d_max": -0.2}, "params.d_max"),                     # empty box
    ({"chi": 0.2}, "params.chi"),                   # reaches -0.2 < d_min = -0.1
    ({"rand_amp": 0.15}, "params.rand_amp"),        # reaches 0.25 > d_max = 0.2
    ({"delta": [0.8, 1.0]}, "params.delta"),        # wrong length
    ({"denominator": "both"}, "variants.denominator"),
    ({"duration": -1.0}, "duration"),
    ({"semantics": "discrete"}, "semantics"),
    ({"seed": -3}, "seed"),
    ({"K_f": "fast"}, "params.K_f"),
    ({"meeting_band": 0.6}, "params.meeting_band"),
])
def test_out_of_domain_values_are_refused_with_field(overrides, field):
    with pytest.raises(ScenarioError) as info:
        scenario.load("paper", overrides=overrides)
    assert info.value.field == field
    assert field in str(info.value) and repr(info.value.value) in str(info.value)
    assert info.value.rule


def test_unknown_override_refused():
    with pytest.raises(ScenarioError) as info:
        scenario.load("paper", overrides={"K_ff": 1.0})
    assert info.value.field == "K_ff" and "unknown" in info.value.rule


def test_parse_override_reads_toml_values():
    assert parse_override("K_f=3") == ("K_f", 3)
    assert parse_override("delta=[0.8, 0.9, 1.0]") == ("delta", [0.8, 0.9, 1.0])
    assert parse_override("denominator=corrected") == ("denominator", "corrected")
    with pytest.raises(ScenarioError):
        parse_override("K_f")


def _write(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(textwrap.dedent(text))
    return path


def test_toml_with_base_and_overrides(tmp_path):
    path = _write(tmp_path, """
        base = "paper"
        seed = 4
        duration = 5.0
        robots = [[-1.0, 1.0, 0.0], [-1.0, -1.0, 0.0]]
        obstacles = []
        [params]
        delta = 0.9
        lambda = 0.4
        delta_tilde = 1.1
        Lambda = [0.6, 0.65]
        [variants]
        denominator = "corrected"
        [leader]
        waypoints = [[0, 0], [3, 0], [3, 3]]
        speed = 0.3
        turn_rate = 0.2
    """)
    sc = scenario.load(path, overrides={"K_f": 3.0})
    assert sc.name == "s" and sc.seed == 4 and sc.n_followers == 2
    assert sc.params["delta"] == [0.9, 0.9] and sc.params["Lambda"] == [0.6, 0.65]
    assert sc.params["K_f"] == 3.0 and sc.variants["denominator"] == "corrected"
    assert sc.params["n_obstacles"] == 0


def test_toml_unknown_keys_and_missing_params(tmp_path):
    with pytest.raises(ScenarioError) as info:
        scenario.load(_write(tmp_path, 'base = "paper"\ncolour = "red"\n'))
    assert info.value.field == "colour"
    with pytest.raises(ScenarioError) as info:
        scenario.load(_write(tmp_path, 'base = "paper"\n[params]\nKf = 2.0\n'))
    assert info.value.field == "params.Kf"
    with pytest.raises(ScenarioError) as info:
        scenario.load(_write(tmp_path, """
            seed = 0
            duration = 1.0
            semantics = "sampled"
            robots = [[1.0, 1.0, 0.0]]
            [params]
            d_min = -0.1
            [variants]
            denominator = "literal"
            rendezvous_omega = "eq14"
            eta_v = "zero"
            avoidance_exit = "corrected"
            [leader]
            segments = [[1.0, 0.1, 0.0]]
        """))
    assert info.value.field == "params.d_max" and info.value.rule.startswith("required")
    assert 'base = "paper"' in info.value.rule  # the usual start is suggested
    with pytest.raises(ScenarioError) as info:
        scenario.load(tmp_path / "nope.toml")
    assert info.value.field == "scenario"


_TWO = {"delta": 0.8, "delta_tilde": 1.0, "lambda": 0.5, "Lambda": 0.7}


def test_robots_on_top_of_each_other_refused():
    with pytest.raises(ScenarioError) as info:
        scenario.from_dict({"base": "paper", "robots": [[1.0, 1.0, 0.0], [1.0, 1.0, 2.0]],
                            "params": _TWO})
    assert info.value.field == "robots[1]" and "on top of robots[0]" in info.value.rule
    with pytest.raises(ScenarioError) as info:
        scenario.from_dict({"base": "paper", "robots": [[0.0, 0.0, 0.0]], "params": _TWO})
    assert info.value.field == "robots[0]" and "leader" in info.value.rule


def test_leader_speed_outside_bounds_refused():
    with pytest.raises(ScenarioError) as info:
        scenario.from_dict({"base": "paper", "leader": {"segments": [[5.0, 0.6, 0.0]]}})
    assert info.value.field == "leader.segments[0]" and "v_L_max" in info.value.rule
    with pytest.raises(ScenarioError) as info:
        scenario.from_dict({"base": "paper", "leader": {"segments": [[5.0, -0.1, 0.0]]}})
    assert "0 <= v_L" in info.value.rule


def test_random_placement_is_reproducible_and_separated():
    raw = {"base": "paper", "robots": {"random": 5, "r_min": 1.0, "r_max": 4.0, "placement_seed": 9},
           "params": {"delta": 0.8, "delta_tilde": 1.0, "lambda": 0.5, "Lambda": 0.7}}
    a, b = scenario.from_dict(raw), scenario.from_dict(raw)
    assert (a.robots == b.robots).all() and a.n_followers == 5
    import numpy as np
    pts = np.vstack(([[0.0, 0.0]], a.robots[:, :2]))
    d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1)) + np.eye(6) * 9
    assert d.min() > 0.7


# Paper conditions that are not physically meaningless: the scenario accepts them and
# `check` reports them with their margins (issue 8). Margins by hand from the rule.
@pytest.mark.parametrize("overrides, condition, margin", [
    ({"kappa": 1.5}, "kappa_lt_1", 1 - 1.5),
    ({"kappa": 0.0}, "kappa_gt_0", 0.0),
    ({"k": 0.0}, "k_gt_0", 0.0),
    ({"k": 1.25}, "k_lt_1", 1 - 1.25),
    ({"rho_2": -0.1}, "rho_2_pos", -0.1),
    ({"K_rdv": 0.0}, "K_rdv_pos", 0.0),
    ({"lambda": 0.7}, "lambda_lt_Lambda[0]", 0.7 - 0.7),
    ({"lambda": [0.5, 0.8, 0.5]}, "lambda_lt_Lambda[1]", 0.7 - 0.8),
    ({"Delta": [0.8, 1.5, 1.5]}, "delta_lt_Delta[0]", 0.8 - 0.8),
    ({"delta_tilde": 0.9}, "delta_lt_delta_tilde[1]", 0.9 - 1.0),
    ({"v_L_max": 2.5}, "v_L_max_le_v_max", 2.0 - 2.5),
    ({"omega_L_max": 25.0}, "omega_L_max_le_omega_max", 20.0 - 25.0),
])
def test_paper_conditions_are_accepted_and_reported_by_check(overrides, condition, margin):
    import proofs
    sc = scenario.load("paper", overrides=overrides)
    res = proofs.check(sc.record(), sc.variants, lemmas=False, feasibility=False)
    cond = {c.id: c for c in res.conditions}[condition]
    assert not cond.holds and cond.margin == pytest.approx(margin, abs=1e-12)


def test_meaningless_only_for_the_variant_that_divides():
    # eq. 16 divides by d_max - d_min; eq. 14 multiplies by it.
    box = {"d_min": 0.0, "d_max": 0.0, "chi": 0.0, "rand_amp": 0.0}
    assert scenario.load("paper", overrides=box).params["d_max"] == 0.0
    with pytest.raises(ScenarioError) as info:
        scenario.load("paper", overrides={**box, "rendezvous_omega": "eq16"})
    assert info.value.field == "params.d_max" and "eq. 16" in info.value.rule
    # literal denominator 1 - d_min = 0
    with pytest.raises(ScenarioError) as info:
        scenario.load("paper", overrides={"d_min": 1.0, "d_max": 1.5, "chi": 0.0, "rand_amp": 0.0})
    assert info.value.field == "params.d_min" and "1 - d_min" in info.value.rule
    # the seeded disturbance always reaches 0; control points can keep d in [1, 1.5]
    sc = scenario.load("paper", overrides={"d_min": 1.0, "d_max": 1.5, "chi": 0.0, "denominator": "corrected",
                                           "disturbance.points": [[[1.2], [1.2]]] * 3})
    assert sc.params["d_min"] == 1.0
