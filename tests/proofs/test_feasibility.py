"""Joint feasibility: the paper's contradictions and an admissible example."""
import math

import proofs
from proofs import conditions, feasibility
from proofs.params import validate, validate_variants

from proofs_cases import CORRECTED, admissible, section4


def run(p, variants=CORRECTED):
    vp = validate(p)
    V = validate_variants(variants)
    return feasibility.feasibility(vp, conditions.specs(V, vp["n_followers"], vp["n_obstacles"]))


def test_section4_is_infeasible_and_names_the_contradictions():
    f = run(section4())
    assert not f.feasible
    fixed = {c["conditions"][0] for c in f.contradictions if c["kind"] == "fixed"}
    # rho_rdv = 0.1 < rho_1 = 2 whatever kappa, eta_bar; 2 + 0.5 > 0.9 * 2
    assert {"rho_rdv_eq13", "rho_1_le_speed_gap"} <= fixed
    # M = 4: -(3/4) C 0.9 + (2/4) 1.6 > 0 even for C = 1: no k helps
    assert 0.5 * 1.6 - 0.75 * 0.9 > 0 and "bracket_neg[M=4]" in fixed
    joint = [set(c["conditions"]) for c in f.contradictions if c["kind"] == "joint"]
    # M = 3 needs cos(k pi) > 0.8/0.9*... i.e. small k, hence a long t_ca, a
    # large lambda_i, a delta_i above it and beyond delta_max = 1.3
    assert any(any(i.startswith("bracket_neg") for i in s) and "delta_lt_delta_max[0]" in s
               for s in joint)


def test_admissible_is_feasible_with_a_checked_example():
    f = run(admissible())
    assert f.feasible and f.contradictions == []
    example = {**admissible(), **f.example}
    res = proofs.check(example, CORRECTED, lemmas=False, feasibility=False)
    assert res.holds


def test_freeing_k_resolves_only_what_k_controls():
    # with k free the search can pick k < 1/2 for M = 2 (one follower, no obstacle)
    p = {**admissible(), "k": 0.9, "lambda": [0.1]}
    assert not proofs.check(p, CORRECTED, lemmas=False, feasibility=False).holds
    f = run(p)
    assert f.feasible
    assert f.example["k"] < 0.5
    assert f.example["lambda"][0] > (1 - f.example["k"]) * math.pi / 10 * 3
