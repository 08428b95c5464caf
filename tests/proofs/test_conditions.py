"""Admissibility conditions: hand margins, boundaries, each failure detected."""
import math

import pytest

import proofs
from proofs import conditions
from proofs.params import validate, validate_variants

from proofs_cases import CORRECTED, admissible, section4


def evaluate(p, variants=None):
    res = proofs.check(p, variants or CORRECTED, lemmas=False, feasibility=False)
    return {c.id: c for c in res.conditions}


def test_section4_reports_the_papers_contradictions():
    c = evaluate(section4())
    # eq. 13: rho_rdv > (v_L_max + 2 eta_bar)/cos^2(kappa pi/2) + rho_1
    assert c["rho_rdv_eq13"].margin == pytest.approx(0.1 - (0.6 / math.cos(math.pi / 4) ** 2 + 2))
    assert not c["rho_rdv_eq13"].holds
    # sec. 3.4: lambda_i > t_ca v_max = (1-k) pi / rho_2 * v_max
    for i in range(3):
        m = c[f"lambda_gt_tca_vmax[{i}]"]
        assert m.margin == pytest.approx(0.5 - 0.1 * math.pi / 0.1 * 2.0)
        assert not m.holds
    # k = 0.9 > 1/2: cos(k pi) < 0, bracket positive for every M
    for M in range(2, 7):
        assert not c[f"bracket_neg[M={M}]"].holds
    # rho_1 = 2 with v_L_max = 0.5 needs (1 + d_min) v_max >= 2.5 > 1.8
    assert c["rho_1_le_speed_gap"].margin == pytest.approx(0.9 * 2 - 2.5)


def test_admissible_set_holds_everywhere():
    # worked out by hand: eq. 13 bound 0.6/0.5 + 0.5 = 1.7 < 2; t_ca v_max =
    # 0.6 pi/10*3 = 0.565 < lambda = 0.6 < delta = 0.8; cos(0.4 pi) > 0 (M = 2)
    c = evaluate(admissible())
    assert all(x.holds for x in c.values()), [x.id for x in c.values() if not x.holds]
    assert c["rho_rdv_eq13"].margin == pytest.approx(2.0 - 1.7)
    assert c["lambda_gt_tca_vmax[0]"].margin == pytest.approx(0.6 - 0.6 * math.pi / 10 * 3)


# (id, override making it fail, override putting it exactly at its boundary, strict)
BREAKS = [
    ("d_min_gt_minus1", {"d_min": -1.2}, {"d_min": -1.0}, True),
    ("d_min_le_d_max", {"d_max": -0.1}, {"d_max": 0.0}, False),
    ("v_L_max_le_v_max", {"v_L_max": 3.5}, {"v_L_max": 3.0}, False),
    ("omega_L_max_le_omega_max", {"omega_L_max": 6.0}, {"omega_L_max": 5.0}, False),
    ("v_L_nonneg", {"v_L_max": -0.1}, {"v_L_max": 0.0}, False),
    ("eta_bar_nonneg", {"eta_bar": -0.01}, {"eta_bar": 0.0}, False),
    ("K_f_pos", {"K_f": -1.0}, None, True),
    ("rho_f_pos", {"rho_f": -0.1}, None, True),
    ("rho_1_pos", {"rho_1": -0.5}, {"rho_1": 0.0}, True),
    ("rho_rdv_pos", {"rho_rdv": -1.0}, None, True),
    ("K_rdv_pos", {"K_rdv": -1.0}, None, True),
    ("rho_2_pos", {"rho_2": -1.0}, None, True),
    ("kappa_gt_0", {"kappa": -0.1}, {"kappa": 0.0}, True),
    ("kappa_lt_1", {"kappa": 1.2}, {"kappa": 1.0}, True),
    ("k_gt_0", {"k": -0.1}, {"k": 0.0}, True),
    ("k_lt_1", {"k": 1.1}, {"k": 1.0}, True),
    ("rho_rdv_eq13", {"rho_rdv": 1.0}, {"rho_rdv": 1.7}, True),
    ("rho_1_le_speed_gap", {"rho_1": 2.6}, {"rho_1": 2.5}, False),
    # eta_v = bound (the default): (v_L_max + 2 eta_bar + rho_rdv)/(1 + d_min) <= v_max = 3
    ("v_rdv_le_v_max", {"rho_rdv": 2.45}, {"rho_rdv": 2.4}, False),
    ("v_f_le_v_max", {"v_max": 0.6}, None, False),
    ("omega_f_le_omega_max", {"omega_max": 3.0}, None, False),
    ("bracket_neg[M=2]", {"k": 0.6}, {"k": 0.5}, True),
    ("lambda_pos[0]", {"lambda": [-0.1]}, {"lambda": [0.0]}, True),
    ("lambda_lt_Lambda[0]", {"Lambda": [0.55]}, {"Lambda": [0.6]}, True),
    ("delta_lt_Delta[0]", {"Delta": [0.7]}, {"Delta": [0.8]}, True),
    ("delta_gt_delta_min[0]", {"delta_min": 0.85}, {"delta_min": 0.8}, True),
    ("delta_lt_delta_max[0]", {"delta_max": 0.75}, {"delta_max": 0.8}, True),
    ("delta_lt_delta_tilde[0]", {"delta_tilde": [0.7]}, {"delta_tilde": [0.8]}, True),
    ("lambda_gt_tca_vmax[0]", {"rho_2": 5.0}, {"lambda": [0.6 * math.pi / 10 * 3]}, True),
    ("Upsilon_defined[0]", {"rho_2": 0.5}, {"rho_2": 0.6 * math.pi * 3 / 1.6}, True),
    ("delta_gt_lambda[0]", {"delta": [0.5], "delta_min": 0.4}, {"delta": [0.6]}, True),
]


@pytest.mark.parametrize("cid, bad, edge, strict", BREAKS, ids=[b[0] for b in BREAKS])
def test_each_failure_detected(cid, bad, edge, strict):
    assert evaluate(admissible())[cid].holds
    broken = evaluate({**admissible(), **bad})[cid]
    assert not broken.holds and broken.margin < 0
    if edge is not None:
        at = evaluate({**admissible(), **edge})[cid]
        assert at.margin == pytest.approx(0.0, abs=1e-9)
        if at.margin == 0.0:
            assert at.holds is (not strict)


def test_every_condition_id_is_covered_by_a_break():
    ids = {c.id for c in proofs.check(admissible(), CORRECTED, lemmas=False,
                                      feasibility=False).conditions}
    assert ids == {b[0] for b in BREAKS}


def test_literal_denominator_changes_the_speed_conditions():
    # v_rdv peak (v_L_max + eta_bar + eta_term + rho_rdv)/D with D = 1 -/+ d_min;
    # eta_term = eta_bar for eta_v = bound (the default), 0 for eta_v = zero
    p = {**admissible(), "d_min": -0.2}
    lit = evaluate(p, {"denominator": "literal"})["v_rdv_le_v_max"]
    cor = evaluate(p, {"denominator": "corrected"})["v_rdv_le_v_max"]
    zero = evaluate(p, {"denominator": "corrected", "eta_v": "zero"})["v_rdv_le_v_max"]
    assert lit.value == pytest.approx(2.6 / 1.2)
    assert cor.value == pytest.approx(2.6 / 0.8)
    assert zero.value == pytest.approx(2.55 / 0.8)


def test_bracket_conditions_follow_the_number_of_participants():
    p = {**section4(), "n_obstacles": 0}
    ids = [c.id for c in proofs.check(p, None, lemmas=False, feasibility=False).conditions
           if c.id.startswith("bracket")]
    assert ids == [f"bracket_neg[M={m}]" for m in range(2, 5)]   # N = 4 robots


def test_relation_and_margin_are_sympy():
    spec = {s.id: s for s in conditions.specs(validate_variants(None), 1, 0)}["lambda_lt_Lambda"]
    assert str(spec.relation) == "lambda_i < Lambda_i"
    assert str(spec.margin) == "Lambda_i - lambda_i"


def test_namespace_derives_Delta():
    vp = validate(admissible())
    ns = conditions.namespace(vp)
    T = math.log(1 + math.pi / 0.1)
    assert float(ns["Delta"][0]) == pytest.approx(0.8 + 0.5 * T)
