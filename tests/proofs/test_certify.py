"""Certified admissibility (proofs.certify, docs/certify.md): pavings against closed forms, witnesses, proofs."""

import math

import numpy as np
import pytest

from proofs import certify as C
from proofs.check import check
from proofs.params import ParameterError, validate, validate_variants

with C.fpu_restored():   # codac's import switches the processor to upward rounding
    pytest.importorskip("codac")

# section 4's values, the `paper` scenario's (formation_model/paper.py)
PAPER = {"n_followers": 3, "n_obstacles": 2, "d_min": -0.1, "d_max": 0.2, "v_L_max": 0.5, "omega_L_max": 0.2,
         "v_max": 2.0, "omega_max": 20.0, "K_f": 5.0, "rho_f": 0.01, "rho_1": 2.0, "rho_rdv": 0.1, "K_rdv": 1.0,
         "kappa": 0.5, "rho_2": 0.1, "k": 0.25, "eta_bar": 0.05, "delta": [0.8, 1.0, 1.2],
         "delta_tilde": [1.0, 1.2, 1.4], "lambda": [0.5] * 3, "Lambda": [0.7] * 3}
VP, VARIANTS = validate(PAPER), validate_variants(None)


def eq13_offset(p):
    # eq. 13: rho_rdv > (v_L_hat + eta_bar)/cos^2(kappa pi/2) + rho_1, v_L_hat at its sup v_L_max + eta_bar
    return (p["v_L_max"] + 2 * p["eta_bar"]) / math.cos(p["kappa"] * math.pi / 2) ** 2


@pytest.mark.parametrize("scale", ["lin", "log"])
def test_eq13_paving_against_its_closed_form_line(scale):
    lo = 1e-3 if scale == "log" else 0.0
    free = {"rho_1": (lo, 4.0), "rho_rdv": (lo, 4.0)}
    eps = 1e-2
    res = C.certify(VP, VARIANTS, free, resolution=eps, conditions=["rho_rdv_eq13"], stop_at_witness=False,
                    report_conditions=False)
    c = eq13_offset(PAPER)          # 1.2 at section 4's values
    assert c == pytest.approx(1.2)
    counts = res.paving.counts()
    assert counts["inside"] > 10 and counts["outside"] > 10 and counts["boundary"] > 10
    for leaf in res.paving.leaves:
        (x0, x1), (y0, y1) = leaf.bounds
        if leaf.cls == "inside":       # every point strictly above the line
            assert y0 - x1 > c
        elif leaf.cls == "outside":    # every point on or below it
            assert leaf.condition == "rho_rdv_eq13" and y1 - x0 <= c
        else:                          # the line crosses the box, whose sides are within EPS
            assert y0 - x1 <= c <= y1 - x0
            v = res.paving.variables
            assert v[0].fraction(x0, x1) <= eps and v[1].fraction(y0, y1) <= eps
    assert sum(res.paving.fractions().values()) == pytest.approx(1.0)


def test_a_known_feasible_box_gives_a_witness_the_ordinary_check_accepts():
    # every condition holds at these values (the ordinary check says so), and the box around them is small
    good = dict(PAPER, d_max=0.1, rho_1=0.3, rho_rdv=1.4, kappa=0.3, k=0.15, rho_2=50.0, omega_max=200.0,
                K_f=1.0, rho_f=0.5)
    good.update({"lambda": [0.6] * 3, "Lambda": [1.0] * 3, "delta": [0.9] * 3, "delta_tilde": [1.5] * 3})
    assert check(good, lemmas=False, feasibility=False).holds
    vp = validate(good)
    # eq. 13 at kappa <= 0.35: 0.6 / cos^2(0.35 pi/2) + 0.3 = 1.125 < 1.35; speed: (0.6 + 1.45)/1.1 < 2
    res = C.certify(vp, VARIANTS, {"rho_rdv": (1.35, 1.45), "kappa": (0.25, 0.35)}, resolution=0.1)
    assert res.verdict == "feasible"
    assert res.witness_min_margin > 0
    again = check(res.witness, lemmas=False, feasibility=False)
    assert again.holds and min(cnd.margin for cnd in again.conditions) > 0
    assert 1.35 <= res.witness["rho_rdv"] <= 1.45
    # the whole box is admissible: one inside box, no bisection
    assert res.paving.counts() == {"inside": 1, "outside": 0, "boundary": 0}


def test_section4_values_are_proven_infeasible_and_each_condition_is_decided():
    res = C.certify(VP, VARIANTS)
    assert res.verdict == "infeasible"
    assert all(leaf.cls == "outside" for leaf in res.paving.leaves)
    per = {c["id"]: c["verdict"] for c in res.per_condition}
    # rho_rdv = 0.1 < rho_1 = 2: eq. 13 cannot hold for any kappa, eta_bar in range
    assert per["rho_rdv_eq13"] == "nowhere"
    # v_L_max + rho_1 = 2.5 > (1 + d_min) v_max = 1.8, nothing free in it
    assert per["rho_1_le_speed_gap"] == "nowhere"
    assert per["kappa_gt_0"] == "everywhere"
    # k small makes the bracket negative (cos(k pi) near 1), k near 1 positive
    assert per["bracket_neg[M=6]"] == "somewhere"
    assert per["K_rdv_pos"] == "everywhere" and res.warnings == []


def test_without_the_fixed_contradictions_the_joint_core_is_proven_infeasible():
    # the deletion filter's irreducible set of proofs.feasibility, now proven over the whole box
    ids = ["bracket_neg[M=6]", "delta_lt_delta_max", "Upsilon_defined", "delta_gt_lambda"]
    res = C.certify(VP, VARIANTS, conditions=ids, resolution=1e-2, yes=True, report_conditions=False)
    assert res.verdict == "infeasible"
    assert set(res.paving.refuting()) <= {f"{i}[0]" if i != "bracket_neg[M=6]" else i for i in ids}
    # dropping any one member leaves a feasible set (each member is needed)
    for drop in ids:
        rest = [i for i in ids if i != drop]
        assert C.certify(VP, VARIANTS, conditions=rest, resolution=1e-2, yes=True,
                         report_conditions=False).verdict == "feasible", drop


def test_undecided_names_the_part_left():
    # a resolution of 1: no bisection, eq. 13's line crosses the single box
    res = C.certify(VP, VARIANTS, {"rho_1": (0.0, 4.0), "rho_rdv": (0.0, 4.0)}, resolution=1.0,
                    conditions=["rho_rdv_eq13"], stop_at_witness=False, report_conditions=False)
    assert res.verdict == "undecided"
    assert res.undecided_fraction == 1.0 and res.undecided_conditions == ["rho_rdv_eq13"]


def test_followers_that_differ_get_one_variable_each():
    p = dict(PAPER, delta=[0.8, 1.0, 1.25])
    variables, instances, _ = C.build_problem(validate(p), VARIANTS, {"lambda": (0.1, 2.0)})
    assert [v.name for v in variables] == ["lambda[0]", "lambda[1]", "lambda[2]"]
    assert "delta_gt_lambda[2]" in {i.id for i in instances}
    variables, instances, _ = C.build_problem(VP, VARIANTS, {"lambda": (0.1, 2.0), "delta": (0.5, 1.0),
                                                            "delta_tilde": (1, 2)})
    assert [v.name for v in variables] == ["lambda", "delta", "delta_tilde"]


@pytest.mark.parametrize("text, rule", [
    ("rho_x=0:1", "must be NAME=LO:HI"), ("kappa=0.5:0.2", "LO must be below HI"), ("kappa=0.5:0.5", "below"),
    ("kappa=0:inf", "finite"), ("kappa=nan:1", "finite"), ("kappa=0:1:2", "two numbers"), ("kappa", "NAME=LO:HI")])
def test_bad_free_ranges_are_refused_naming_the_field(text, rule):
    with pytest.raises(ParameterError, match=rule) as err:
        C.parse_free([text], VP)
    assert "--free" in str(err.value)


def test_a_name_given_twice_and_an_unknown_condition_are_refused():
    with pytest.raises(ParameterError, match="given twice"):
        C.parse_free(["k=0:1", "k=0.1:0.5"], VP)
    with pytest.raises(ParameterError, match="unknown condition id"):
        C.certify(VP, VARIANTS, {"k": (0.1, 0.5)}, conditions=["no_such"])


def test_a_name_no_condition_reads_is_a_warning():
    # every parameter is read by some condition (K_rdv by K_rdv_pos); among chosen ones, not
    res = C.certify(VP, VARIANTS, {"K_rdv": (0.1, 10.0), "kappa": (0.1, 0.9)}, conditions=["kappa_gt_0"],
                    report_conditions=False)
    assert res.warnings == ["K_rdv: no kept condition depends on it"]
    assert res.verdict == "feasible"


@pytest.mark.parametrize("eps", [0, -1e-3, float("nan"), float("inf"), 2.0])
def test_resolutions_outside_0_1_are_refused(eps):
    with pytest.raises(ParameterError, match=r"\(0, 1\]"):
        C.certify(VP, VARIANTS, {"k": (0.1, 0.5)}, resolution=eps)


def test_a_resolution_too_fine_is_refused_with_its_estimate_unless_yes():
    # delta_tilde differs between the paper's followers: lambda and delta get one variable each, d = 1 + 3 + 3
    free = {"k": (0.1, 0.9), "lambda": (0.1, 10.0), "delta": (0.5, 2.0)}
    eps = 1e-2
    expected = 2 * 7 * (1 / eps) ** 6            # 2 d (1/EPS)^(d-1)
    with pytest.raises(ParameterError, match="above the limit") as err:
        C.certify(VP, VARIANTS, free, resolution=eps)
    assert f"{expected:.3g}" in str(err.value) and "--yes" in str(err.value)
    assert "d = 7" in str(err.value)
    assert C.estimate_boxes(7, C.default_resolution(7)) <= C.MAX_BOXES * (1 + 1e-12)


def test_the_box_limit_stops_the_bisection_and_says_so():
    free = {"rho_1": (0.0, 4.0), "rho_rdv": (0.0, 4.0)}
    variables, instances, _ = C.build_problem(VP, VARIANTS, free, conditions=["rho_rdv_eq13"])
    paving = C.pave(variables, instances, VP, 1e-3, max_boxes=50)
    assert paving.limit_reached and paving.boxes == 50
    assert sum(paving.fractions().values()) == pytest.approx(1.0)   # the leaves still cover the box


@pytest.mark.parametrize("variants", [{}, {"denominator": "corrected", "eta_v": "zero"}])
def test_translation_is_enclosing_at_random_points(variants):
    # codac's enclosure over a box contains the numeric twin at points of it (every condition; the corrected
    # reading brings Min into the bracket and a product rho_0)
    rng = np.random.default_rng(0)
    variants = validate_variants(variants)
    free = {"k": (0.05, 0.95), "lambda": (0.1, 5.0), "eta_bar": (0.0, 0.5), "kappa": (0.1, 0.9),
            "omega_max": (1.0, 100.0), "d_max": (0.0, 0.5)}
    variables, instances, _ = C.build_problem(VP, variants, free)
    paving = C.pave(variables, instances, VP, 1.0, max_boxes=1)
    import codac
    points = []
    for _ in range(20):
        params = C.witness_params(VP, variables, [rng.uniform(v.lo, v.hi) for v in variables])
        points.append({cnd.id: cnd.margin for cnd in check(params, variants, lemmas=False,
                                                             feasibility=False).conditions})
    for inst in instances:
        with C.fpu_restored():
            enc = inst._fn(codac.IntervalVector([codac.Interval(v.lo, v.hi) for v in variables]))
        for margins in points:
            assert enc.lb() - 1e-12 <= margins[inst.id] <= enc.ub() + 1e-12, inst.id
    assert paving.boxes == 1


def test_yes_goes_on_above_the_estimate():
    free = {"k": (0.01, 0.99), "kappa": (0.1, 0.9), "eta_bar": (0.0, 0.5)}
    ids = ["bracket_neg[M=2]", "kappa_gt_0", "eta_bar_nonneg"]
    with pytest.raises(ParameterError, match="6e\\+06 boxes"):   # 2 * 3 * 1000**2
        C.certify(VP, VARIANTS, free, resolution=1e-3, conditions=ids)
    res = C.certify(VP, VARIANTS, free, resolution=1e-3, conditions=ids, yes=True, stop_at_witness=False,
                    report_conditions=False)
    # only k is bisected (the one boundary, cos(k pi) (1 - d_min) = 0 at k = 1/2): a few dozen boxes
    assert res.verdict == "feasible" and res.paving.boxes < 100
    inside = [lf.bounds[0] for lf in res.paving.leaves if lf.cls == "inside"]
    assert max(hi for _, hi in inside) <= 0.5


def test_a_held_interval_makes_inside_hold_for_all_its_values():
    # eta_bar in [0, 0.1] held whole: eq. 13's line moves between offsets 1.0 (eta_bar = 0) and 1.4 (0.1)
    free = {"rho_1": (0.0, 4.0), "rho_rdv": (0.0, 4.0), "eta_bar": (0.0, 0.1)}
    res = C.certify(VP, VARIANTS, free, held=("eta_bar",), resolution=1e-2, conditions=["rho_rdv_eq13"],
                    stop_at_witness=False, report_conditions=False)
    lo_c, hi_c = eq13_offset(dict(PAPER, eta_bar=0.0)), eq13_offset(dict(PAPER, eta_bar=0.1))
    assert (lo_c, hi_c) == pytest.approx((1.0, 1.4))
    counts = res.paving.counts()
    assert counts["inside"] and counts["outside"]
    for leaf in res.paving.leaves:
        (x0, x1), (y0, y1), held = leaf.bounds
        assert held == (0.0, 0.1)                     # never bisected
        if leaf.cls == "inside":
            assert y0 - x1 > hi_c
        elif leaf.cls == "outside":
            assert y1 - x0 <= lo_c


def test_codac_leaves_the_rounding_mode_of_the_process_as_it_was():
    # codac rounds upward and left the processor so: numpy's 1/3 then ended in ...556, and the campaign
    # stores that a test ran later in the same process no longer matched their checksums
    one, three = np.float64(1.0), np.float64(3.0)
    assert (one / three).hex() == "0x1.5555555555555p-2"     # round to nearest
    C.certify(VP, VARIANTS, {"rho_1": (0.0, 4.0), "rho_rdv": (0.0, 4.0)}, resolution=0.1)
    assert (one / three).hex() == "0x1.5555555555555p-2"
    with C.fpu_restored():
        import codac
        assert codac.Interval(1) / codac.Interval(3) is not None
    assert (one / three).hex() == "0x1.5555555555555p-2"
