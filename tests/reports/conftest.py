"""Synthetic report material shared by the writer and schema tests."""

import copy

import pytest


_DOC = {
    "schema_version": 1,
    "scenario": "synthetic",
    "semantics": "continuous",
    "variants": {"denominator": "corrected"},
    "status": "finished",
    "message": "reached the end of the time span",
    "admissible": False,
    "admissibility": [
        {"id": "lambda_gt_tca_vmax", "equation": "section 3.4", "holds": False, "margin": -1.25,
         "meaning": "no collision while orienting", "value": 1.0, "bound": 2.25, "detail": ""},
        {"id": "kappa_range", "equation": "eq. 13", "holds": True, "margin": 0.5,
         "meaning": "0 < kappa < 1", "value": 0.5, "bound": 1.0, "detail": ""},
    ],
    "lemmas": [{"id": "lemma1", "equation": "eq. 10-11", "holds": True, "argument": "vertices",
                "counterexample": None, "violation": None}],
    "derived": {"T_f_bar": 1.5, "Delta": [1.25, 1.5]},
    "bounds": [
        {"id": "eq11_eps_f_envelope", "equation": "eq. 11", "robot": "f1", "holds": False, "margin": -0.03125,
         "first_violation_t": 0.01, "applies_from": 0.0, "applies_to": 4.0},
        {"id": "following_z1_le_Delta", "equation": "after eq. 12", "robot": "f1", "holds": True,
         "margin": 0.4375, "first_violation_t": None, "applies_from": 0.0, "applies_to": 4.0},
        {"id": "eq20_gamma_envelope", "equation": "eq. 20", "robot": "f1", "holds": None, "margin": None,
         "first_violation_t": None, "applies_from": None, "applies_to": None},
    ],
    "zeno": {"accumulation_time": None, "agents": {"f1": {"verdict": "none", "switches": 2}}, "candidates": []},
}


@pytest.fixture
def doc():
    """A valid verdicts document with a violated, a holding and a non-applicable bound."""
    return copy.deepcopy(_DOC)


@pytest.fixture
def png():
    """A valid one-pixel PNG (hand-assembled bytes of a 1x1 white image)."""
    import base64

    return base64.b64decode(
        "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAIAAACQd1PeAAAADElEQVR4nGP4//8/AAX+Av4N70a4AAAAAElFTkSuQmCC")
