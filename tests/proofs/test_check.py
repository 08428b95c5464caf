"""check(): derived values, JSON schema, table, invalid input, grid."""
import json
import math

import numpy as np
import pytest

import proofs
from proofs.params import ParameterError

from proofs_cases import CORRECTED, admissible, section4


@pytest.fixture(scope="module")
def paper_result():
    return proofs.check(section4(), CORRECTED)


def test_derived_hand(paper_result):
    d = paper_result.derived
    T_f = math.log(1 + 500 * math.pi) / 5
    assert d["T_f_bar"] == pytest.approx(T_f)
    assert d["T_rdv_bar"] == pytest.approx(math.log(1 + 10 * math.pi))
    assert d["t_ca"] == pytest.approx(math.pi)
    assert d["Delta"] == pytest.approx([x + 0.5 * T_f for x in (0.8, 0.9, 1.0)])
    # 1 + lambda_i - t_ca v_max = 1.5 - 2 pi < 0: Conjecture 5's Upsilon_i is undefined
    assert d["Upsilon"] == [None, None, None]
    assert d["M"] == [2, 3, 4, 5, 6]


def test_upsilon_where_defined():
    p = section4()
    p.update({"lambda": [7.0, 7.0, 7.5], "Lambda": [8.0, 8.0, 9.0], "delta": [7.2, 7.3, 7.7],
              "delta_tilde": [7.5, 7.6, 8.0], "delta_max": 10.0})
    d = proofs.check(p, CORRECTED, lemmas=False, feasibility=False).derived
    # t_ca v_max = (1 - k) pi / rho_2 * v_max = 0.1 pi / 0.1 * 2 = 2 pi
    tcv = 2 * math.pi
    assert d["Upsilon"] == pytest.approx([9.0 / (8.0 - tcv) - 1, 9.0 / (8.0 - tcv) - 1,
                                          10.0 / (8.5 - tcv) - 1])


def test_json_schema(paper_result):
    doc = json.loads(paper_result.to_json())
    assert {"derived", "conditions", "lemmas", "feasibility", "variants"} <= set(doc)
    assert {"T_f_bar", "T_rdv_bar", "t_ca", "Delta", "Upsilon"} <= set(doc["derived"])
    for c in doc["conditions"]:
        assert {"id", "equation", "holds", "margin", "detail", "value", "bound"} <= set(c)
    for lem in doc["lemmas"]:
        assert {"id", "holds", "argument", "counterexample", "violation"} <= set(lem)
    assert doc["feasibility"]["feasible"] is False
    assert doc["holds"] is False


def test_table_lists_every_condition(paper_result):
    lines = paper_result.table().splitlines()
    assert lines[0].split() == ["id", "equation", "value", "bound", "margin", "holds"]
    assert len(lines) == 2 + len(paper_result.conditions)
    row = next(x for x in lines if x.startswith("rho_rdv_eq13"))
    assert row.split()[-1] == "NO" and "-3.1" in row


def test_variants_recorded_and_defaults_are_the_paper_scenarios():
    # issue 8: check(params) without variants checks the reading the simulator runs
    # (formation_model/paper.py: literal, eq14, eta_v = bound, avoidance_exit = corrected)
    res = proofs.check(admissible(), None, lemmas=False, feasibility=False)
    assert res.variants == {"denominator": "literal", "rendezvous_omega": "eq14",
                            "eta_v": "bound", "avoidance_exit": "corrected"}


@pytest.mark.parametrize("change, field", [
    ({"K_f": None}, "K_f"),
    ({"K_f": "five"}, "K_f"),
    ({"K_f": float("nan")}, "K_f"),
    ({"delta": [0.8, 0.9]}, "delta"),
    ({"lambda": 0.5}, "lambda"),
    ({"n_followers": 0}, "n_followers"),
    ({"n_obstacles": 1.5}, "n_obstacles"),
])
def test_invalid_parameters_refused(change, field):
    p = admissible()
    for key, value in change.items():
        if value is None:
            del p[key]
        else:
            p[key] = value
    with pytest.raises(ParameterError) as err:
        proofs.check(p, None)
    assert err.value.field.startswith(field)
    assert field in str(err.value)
    assert isinstance(err.value, ValueError)


def test_invalid_variants_refused():
    with pytest.raises(ParameterError, match="denominator.*'literal', 'corrected'"):
        proofs.check(admissible(), {"denominator": "exact"})
    with pytest.raises(ParameterError, match="unknown variant key"):
        proofs.check(admissible(), {"colour": "red"})


def test_margins_grid_shape_and_hand_values():
    K = np.linspace(1, 10, 200)
    rho = np.logspace(-3, 0, 200)
    g = proofs.margins_grid(admissible(), CORRECTED, {"K_f": K, "rho_f": rho})
    assert g["delta_lt_Delta[0]"].shape == (200, 200)
    # margin of delta < Delta is v_L_max T_f_bar
    i, j = 17, 123
    assert g["delta_lt_Delta[0]"][i, j] == pytest.approx(
        0.5 * math.log(1 + K[i] * math.pi / rho[j]) / K[i])
    assert g["rho_f_pos"].min() > 0


def test_margins_grid_per_follower_key():
    lam = np.linspace(0.1, 1.0, 10)
    g = proofs.margins_grid(section4(), CORRECTED, {"lambda": lam, "k": np.array([0.5, 0.9])})
    t_ca = (1 - np.array([0.5, 0.9])) * math.pi / 0.1
    assert g["lambda_gt_tca_vmax[2]"] == pytest.approx(lam[:, None] - 2 * t_ca[None, :])
