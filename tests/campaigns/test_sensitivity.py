"""Sobol indices (campaigns.sensitivity): closed forms, then a short grouped campaign on ``paper``."""

import math

import numpy as np
import pytest

from campaigns.sensitivity import MIN_BASE_SAMPLES, base_samples, groups_of, run_sensitivity, sobol_indices
from campaigns.space import SpaceError, parse_space
from formation_model import scenario

pytest.importorskip("SALib")


def _design(problem, n, seed=0):
    from SALib.sample import sobol

    return sobol.sample(problem, n, calc_second_order=False, scramble=True, seed=seed)


def test_ishigami_against_its_closed_form():
    # f = sin x1 + a sin^2 x2 + b x3^4 sin x1 on [-pi, pi]^3 (Ishigami and Homma 1990), a = 7, b = 0.1:
    # V = a^2/8 + b pi^4/5 + b^2 pi^8/18 + 1/2, V1 = (1 + b pi^4/5)^2 / 2, V2 = a^2/8,
    # VT3 = 8 b^2 pi^8 / 225, V3 = 0.
    a, b = 7.0, 0.1
    V = a * a / 8 + b * math.pi ** 4 / 5 + b * b * math.pi ** 8 / 18 + 0.5
    V1 = (1 + b * math.pi ** 4 / 5) ** 2 / 2
    V2 = a * a / 8
    VT3 = 8 * b * b * math.pi ** 8 / 225
    exact_S = [V1 / V, V2 / V, 0.0]
    exact_ST = [(V1 + VT3) / V, V2 / V, VT3 / V]
    problem = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[-math.pi, math.pi]] * 3}
    X = _design(problem, 4096)
    Y = np.sin(X[:, 0]) + a * np.sin(X[:, 1]) ** 2 + b * X[:, 2] ** 4 * np.sin(X[:, 0])
    res = sobol_indices(problem, Y)
    for k in range(3):
        assert abs(res["S1"][k] - exact_S[k]) <= max(3 * res["S1_conf"][k], 0.02), (k, res)
        assert abs(res["ST"][k] - exact_ST[k]) <= max(3 * res["ST_conf"][k], 0.02), (k, res)


def test_linear_additive_groups_against_their_closed_form():
    # Y = sum c_j X_j, X_j uniform on [0, 1] (variance 1/12 each): a group's first-order and
    # total index are both sum_{j in A} c_j^2 / sum_j c_j^2 (no interaction).
    c = np.array([1.0, 2.0, 3.0, 0.5])
    groups = ["A", "A", "B", "C"]
    problem = {"num_vars": 4, "names": ["x0", "x1", "x2", "x3"], "bounds": [[0.0, 1.0]] * 4, "groups": groups}
    X = _design(problem, 1024, seed=3)
    res = sobol_indices(problem, X @ c)
    total = float(c @ c)
    exact = {"A": (1 + 4) / total, "B": 9 / total, "C": 0.25 / total}
    assert res["groups"] == ["A", "B", "C"]
    for k, g in enumerate(res["groups"]):
        assert res["S1"][k] == pytest.approx(exact[g], abs=max(3 * res["S1_conf"][k], 0.01))
        assert res["ST"][k] == pytest.approx(exact[g], abs=max(3 * res["ST_conf"][k], 0.01))


def _base(duration=2.0):
    return scenario.load("paper", overrides={"duration": duration, "semantics": "sampled"})


def test_groups_of_a_space():
    space = parse_space(["poses=0.1", "headings=0.2", "K_f=4:6", "disturbance=2"], _base(),
                        allow_disturbance=True)
    groups = groups_of(space)
    assert list(dict.fromkeys(groups)) == ["poses_0", "poses_1", "poses_2", "headings", "K_f", "disturbance"]
    assert groups.count("poses_1") == 2 and groups.count("headings") == 3 and groups.count("disturbance") == 12


@pytest.mark.parametrize("groups", [2, 4, 6])
def test_runs_below_the_minimum_are_refused_naming_it(groups):
    minimum = MIN_BASE_SAMPLES * (groups + 2)
    assert base_samples(minimum, groups) == MIN_BASE_SAMPLES
    with pytest.raises(SpaceError, match=f"at least {minimum}"):
        base_samples(minimum - 1, groups)
    # The largest power of 2 that fits the budget.
    assert base_samples(minimum * 3, groups) == 2 * MIN_BASE_SAMPLES


def test_paper_campaign_is_grouped_stored_and_resumed(tmp_path):
    base = _base()
    kw = dict(out=tmp_path / "s", runs=96, perturb=["poses=0.1", "headings=0.2"], workers=1, progress=False,
              check_rate=0.0)
    s = run_sensitivity(base, **kw)
    assert s["groups"] == ["poses_0", "poses_1", "poses_2", "headings"] and s["runs"] == 96
    ev = [e for e in s["indices"] if e["evaluable"]]
    assert ev and all(len(e["S1"]) == len(e["ST"]) == 4 for e in ev)
    # The closest approach of follower 0 within 2 s depends on where it and its neighbour start:
    # its heading (3 coordinates among 9) is no part of a distance at t = 0.
    sep = next(e for e in ev if e["output"] == "min_separation_0")
    assert max(sep["ST"][:3]) > sep["ST"][3]
    # Not evaluable: the parameter-level bound is one constant; bounds applying in some runs only.
    const = next(e for e in s["indices"] if e["id"] == "lambda_gt_tca_vmax")
    assert not const["evaluable"] and "no variance" in const["note"]
    again = run_sensitivity(base, **kw)
    assert again["runs_computed"] == 0 and again["indices"] == s["indices"]
    assert (tmp_path / "s" / "figures" / "sobol_indices.png").is_file()
    assert "Sobol indices" in (tmp_path / "s" / "report.md").read_text()
