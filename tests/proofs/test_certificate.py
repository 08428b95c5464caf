"""Certificates (proofs.certificate, docs/certify.md): the independent re-check confirms them and catches tampering."""

import copy
import json

import pytest

from proofs import certificate as K
from proofs import certify as C
from proofs.params import validate, validate_variants

with C.fpu_restored():   # codac's import switches the processor to upward rounding
    pytest.importorskip("codac")

from test_certify import PAPER, VP, VARIANTS, eq13_offset  # noqa: E402

EQ13 = dict(free={"rho_1": (0.0, 4.0), "rho_rdv": (0.0, 4.0)}, resolution=1e-2, conditions=["rho_rdv_eq13"],
            stop_at_witness=False, report_conditions=False)


def _doc(**kw):
    cert = C.certify(VP, VARIANTS, **kw)
    # through JSON, as a file would be read
    return json.loads(json.dumps(K.document(cert, scenario="paper", vp=VP, variants=VARIANTS)))


def _leaves(node, trail="R"):
    if "split" in node:
        yield from _leaves(node["low"], trail + "L")
        yield from _leaves(node["high"], trail + "H")
    else:
        yield trail, node


def test_paper_certificate_of_infeasibility_is_confirmed(tmp_path):
    cert = C.certify(VP, VARIANTS, report_conditions=False)
    K.write(tmp_path / "certificate.json", cert, scenario="paper", vp=VP, variants=VARIANTS)
    res = K.verify(tmp_path / "certificate.json")
    assert res.ok, res.failures
    assert res.verdict == "infeasible" and res.checked["outside"] == 1


def test_paving_certificate_is_confirmed_leaf_by_leaf():
    doc = _doc(**EQ13)
    res = K.verify(doc)
    assert res.ok, res.failures[:3]
    assert res.checked["inside"] > 10 and res.checked["outside"] > 10 and res.checked["witness"] == 1


def test_a_tampered_split_is_caught():
    doc = _doc(**EQ13)
    c = eq13_offset(PAPER)
    # move an outside leaf's upper rho_rdv end above the line: refit the tree and the recorded bounds together
    tampered = copy.deepcopy(doc)
    for trail, leaf in _leaves(tampered["tree"]):  # noqa: B007 (trail is read after the break)
        (x0, x1), (y0, y1) = leaf["bounds"]
        if leaf["class"] == "outside" and y1 - x0 < c < y1 + 0.5 - x0 and y1 + 0.5 <= 4.0:
            leaf["bounds"][1][1] = y1 + 0.5
            break
    res = K.verify(tampered)
    assert not res.ok
    assert any(trail in f for f in res.failures)


def test_a_tampered_class_or_condition_is_caught():
    doc = _doc(**EQ13)
    for change in ("class", "condition"):
        tampered = copy.deepcopy(doc)
        for _, leaf in _leaves(tampered["tree"]):
            if leaf["class"] == ("boundary" if change == "class" else "outside"):
                if change == "class":
                    leaf.update({"class": "outside", "condition": "rho_rdv_eq13"})
                else:
                    leaf["condition"] = "rho_1_pos"
                break
        res = K.verify(tampered)
        assert not res.ok, change


def test_a_recorded_enclosure_that_does_not_refute_is_caught():
    # the claim an outside leaf records (codac's enclosure of the margin) must
    # itself refute the condition, even where mpmath's own re-evaluation does
    doc = _doc(**EQ13)
    tampered = copy.deepcopy(doc)
    trail, leaf = next((t, lf) for t, lf in _leaves(tampered["tree"]) if lf["class"] == "outside")
    lo, hi = leaf["enclosure"]
    assert hi < 0                               # as written: refuting
    leaf["enclosure"] = [lo, 0.5]
    res = K.verify(tampered)
    assert not res.ok
    assert any(trail in f and "does not refute" in f for f in res.failures)


def test_a_tampered_split_value_is_caught():
    doc = _doc(**EQ13)
    tampered = copy.deepcopy(doc)
    j, value = tampered["tree"]["split"]
    tampered["tree"]["split"][1] = value * 1.5   # the leaves below no longer match the tree
    assert not K.verify(tampered).ok


def test_a_changed_parameter_or_witness_is_caught():
    doc = _doc(**EQ13)
    tampered = copy.deepcopy(doc)
    tampered["params"]["eta_bar"] = 0.3            # moves eq. 13's line: the proofs no longer hold
    assert not K.verify(tampered).ok
    tampered = copy.deepcopy(doc)
    tampered["witness"]["rho_rdv"] = 0.5          # below the line
    res = K.verify(tampered)
    assert not res.ok and any("witness" in f for f in res.failures)


def test_an_infeasibility_claim_with_a_boundary_leaf_is_refused():
    doc = _doc(**EQ13)
    doc["verdict"] = "infeasible"
    assert any("boundary leaf" in f for f in K.verify(doc).failures)


def test_touching_corners_are_confirmed():
    # delta_gt_lambda over ranges split at the same points: leaves meet the line delta = lambda at corners
    ids = ["bracket_neg[M=6]", "delta_lt_delta_max", "Upsilon_defined", "delta_gt_lambda"]
    doc = _doc(conditions=ids, resolution=1e-2, yes=True, report_conditions=False)
    res = K.verify(doc)
    assert res.ok, res.failures[:3]
    assert res.verdict == "infeasible"


@pytest.mark.parametrize("text, field", [("not json", "not JSON"), ('{"format": "x"}', "format"),
                                         (json.dumps({"format": K.FORMAT, "version": 99}), "version")])
def test_unreadable_files_name_the_problem(tmp_path, text, field):
    path = tmp_path / "c.json"
    path.write_text(text)
    with pytest.raises(K.CertificateError, match=field):
        K.verify(path)


def test_certificate_of_other_followers_is_checked_per_follower():
    p = dict(PAPER, delta=[0.8, 1.0, 1.25])
    vp = validate(p)
    cert = C.certify(vp, validate_variants(None), {"lambda": (0.1, 2.0)}, resolution=0.05,
                     conditions=["delta_gt_lambda"], stop_at_witness=False, report_conditions=False)
    doc = json.loads(json.dumps(K.document(cert, scenario="x", vp=vp, variants=validate_variants(None))))
    assert K.verify(doc).ok
