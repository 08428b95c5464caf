"""Verdict matrix data, the ensemble argument of build_report, and the report layout."""

import json
import math
import re

import numpy as np
import pytest

from reports import matrix
from reports.build import validate_ensemble
from reports.content import evidence_headlines, trace_verdict
from reports.html import render_html
from reports.markdown import render_markdown
from reports.verdicts import VerdictsSchemaError, validate_verdicts

# 7 of 20 runs: the Clopper-Pearson 95 % two-sided interval, whose ends are the
# beta quantiles B^-1(0.025; 7, 14) and B^-1(0.975; 8, 13) (tabulated values).
CI_7_20 = [0.15391, 0.59219]


def _ensemble():
    return {"runs": 20, "confidence": 0.95, "stopping": {"rule": "fixed", "stopped_early": False},
            "verdicts": [
                {"id": "finished", "robot": None, "holds": 20, "runs": 20, "fraction": 1.0, "ci": [0.8316, 1.0]},
                {"id": "eq11_eps_f_envelope", "robot": "f1", "holds": 7, "runs": 20, "fraction": 0.35,
                 "ci": CI_7_20},
                {"id": "eq11_eps_f_envelope", "robot": "f2", "holds": 20, "runs": 20, "fraction": 1.0,
                 "ci": [0.8316, 1.0]},
                {"id": "zeno_none", "robot": "f1", "holds": 18, "runs": 20, "fraction": 0.9, "ci": [0.683, 0.988]},
                {"id": "following_z1_le_Delta", "robot": "f1", "holds": 0, "applicable": 0, "runs": 20,
                 "fraction": None, "ci": None},
            ]}


def test_clopper_pearson_hand_values_are_what_scipy_gives():
    # Guards the constant above (and documents the definition): exact two-sided interval.
    from scipy.stats import binomtest

    ci = binomtest(7, 20).proportion_ci(0.95, method="exact")
    assert [ci.low, ci.high] == pytest.approx(CI_7_20, abs=1e-5)


def test_matrix_rows_registry_first_columns_followers_then_run():
    d = matrix.verdict_matrix_data(_ensemble()["verdicts"])
    # registered bounds in registry order (eq11 before following_z1_le_Delta), then the others as they come
    assert d["rows"] == ["eq11_eps_f_envelope", "following_z1_le_Delta", "finished", "zeno_none"]
    assert d["columns"] == ["f1", "f2", "run"]
    assert d["fraction"][0].tolist() == [0.35, 1.0, pytest.approx(np.nan, nan_ok=True)]
    assert d["holds"][0, 0] == 7 and d["runs"][0, 0] == 20
    assert (d["ci_low"][0, 0], d["ci_high"][0, 0]) == tuple(CI_7_20)
    assert math.isnan(d["fraction"][1, 0]) and d["present"][1, 0]  # applied in no run
    assert d["applicable"][1, 0] == 0 and d["runs"][1, 0] == 20
    assert d["applicable"][0, 0] == 20  # no "applicable" key: all the runs
    assert not d["present"][0, 2] and d["present"][2, 2]
    assert d["equations"][:2] == ["eq. 11", "after eq. 12"] and d["equations"][3] == ""
    assert matrix._cell_text(d, 0, 0) == "7/20 (of 20)\n[0.15, 0.59]"
    assert matrix._cell_text(d, 1, 0) == "n/e (0 of 20)"


def test_cell_reads_holds_of_applicable_of_runs_and_not_evaluable_has_no_interval():
    from campaigns.stats import clopper_pearson

    ci = list(clopper_pearson(14, 493, 0.95))
    d = matrix.verdict_matrix_data([
        {"id": "eq11_eps_f_envelope", "robot": "follower[1]", "holds": 14, "applicable": 493, "runs": 500,
         "fraction": 14 / 493, "ci": ci},
        {"id": "conj5_z2", "robot": "follower[1]", "holds": 0, "applicable": 0, "runs": 500, "fraction": None,
         "ci": None}])
    assert matrix._cell_text(d, 0, 0) == f"14/493 (of 500)\n[{ci[0]:.2f}, {ci[1]:.2f}]"
    assert matrix._cell_text(d, 1, 0) == "n/e (0 of 500)"
    assert math.isnan(d["fraction"][1, 0]) and math.isnan(d["ci_low"][1, 0])  # grey, no interval
    assert matrix.count_text({"holds": 5, "applicable": 7, "runs": 10}) == "5/7 (of 10)"


def test_matrix_refuses_counts_that_do_not_nest():
    v = {"id": "b", "robot": "f1", "holds": 5, "applicable": 7, "runs": 10, "fraction": 5 / 7, "ci": [0.3, 0.9]}
    with pytest.raises(ValueError, match=r"applicable = 11 is not in \[0, runs = 10\]"):
        matrix.verdict_matrix_data([dict(v, applicable=11)])
    with pytest.raises(ValueError, match=r"holds = 8 is not in \[0, applicable = 7\]"):
        matrix.verdict_matrix_data([dict(v, holds=8)])
    with pytest.raises(ValueError, match="not evaluable"):
        matrix.verdict_matrix_data([dict(v, holds=0, applicable=0)])


def test_matrix_refuses_a_broken_contract():
    v = _ensemble()["verdicts"]
    with pytest.raises(ValueError, match=r"verdicts\[0\] \('finished'\): missing key\(s\) ci"):
        matrix.verdict_matrix_data([{k: x for k, x in v[0].items() if k != "ci"}])
    with pytest.raises(ValueError, match=r"holds = 21 is not in \[0, runs = 20\]"):
        matrix.verdict_matrix_data([dict(v[0], holds=21)])


def test_single_run_verdicts(doc):
    s = matrix.single_run_verdicts(doc["bounds"], "finished")
    assert [(x["id"], x["holds"], x["runs"], x["fraction"]) for x in s] == [
        ("eq11_eps_f_envelope", 0, 1, 0.0), ("following_z1_le_Delta", 1, 1, 1.0),
        ("eq20_gamma_envelope", 0, 1, None), ("finished", 1, 1, 1.0)]
    assert [x["applicable"] for x in s] == [1, 1, 0, 1]
    d = matrix.verdict_matrix_data(s)
    assert [matrix._cell_text(d, r, 0) for r in range(3)] == ["VIOLATED", "holds", "n/a"]


@pytest.mark.parametrize("mutate, message", [
    (lambda e: e.update(runs=0), "ensemble.runs: 0 is not an integer >= 1"),
    (lambda e: e.update(runs=True), "ensemble.runs: True"),
    (lambda e: e.update(confidence=1.0), "ensemble.confidence: 1.0 is not a number in (0, 1)"),
    (lambda e: e.pop("stopping"), "ensemble: missing key(s) stopping"),
    (lambda e: e.update(verdicts={}), "ensemble.verdicts: dict is not a list"),
    (lambda e: e.update(runs=10), r"ensemble.verdicts[0].runs: 20 exceeds ensemble.runs = 10"),
])
def test_ensemble_argument_is_validated(mutate, message):
    e = _ensemble()
    mutate(e)
    with pytest.raises(ValueError, match=re.escape(message)):
        validate_ensemble(e)


def test_ensemble_in_the_schema(doc):
    doc["ensemble"] = validate_ensemble(_ensemble())
    doc["provenance"] = {"package": "formation-hybrid"}
    validate_verdicts(doc)
    json.dumps(doc, allow_nan=False)
    doc["ensemble"]["verdicts"][1]["holds"] = 0.5
    with pytest.raises(VerdictsSchemaError, match=r"\$.ensemble.verdicts\[1\].holds"):
        validate_verdicts(doc)
    doc["ensemble"] = None
    validate_verdicts(doc)


def test_this_trace_is_one_sample(doc):
    doc["ensemble"] = _ensemble()
    assert trace_verdict(doc, "eq11_eps_f_envelope", "f1") is False  # the fixture's bound is violated
    assert trace_verdict(doc, "finished", None) is True
    # the fixture's Zeno analysis says 'none' for f1; its summary has no final modes
    assert trace_verdict(doc, "zeno_none", "f1") is True
    assert trace_verdict(doc, "final_following", "f1") == "unknown"
    doc_with_modes = {**doc, "summary": {**doc.get("summary", {}), "final_modes": {"f1": "avoidance"}}}
    assert trace_verdict(doc_with_modes, "final_following", "f1") is False
    head = evidence_headlines(doc)
    # one row per id, its worst follower: eq11 -> f1 (0.35 < 1.0); never-applied last within an id
    rows = {r[0]: r for r in head.rows}
    assert rows["eq11_eps_f_envelope"][1:] == ["f1", "7/20 (of 20)", "0.35", "[0.15391, 0.59219]", "VIOLATED"]
    assert rows["following_z1_le_Delta"][2:5] == ["n/e (0 of 20)", "n/e", "-"]
    assert rows["finished"][1] == "run" and rows["finished"][5] == "holds"
    assert rows["zeno_none"][5] == "holds"
    assert head.ok[list(rows).index("eq11_eps_f_envelope")] is None  # neither always nor never


def test_layout_evidence_then_verdict_then_figures_then_tables(doc, png):
    from reports.content import ReportFigure

    figs = [ReportFigure("fig0_verdict_matrix", "Verdict matrix", "m", png, lead=True),
            ReportFigure("fig1_paths", "Fig. 1", "p", png)]
    for render in (render_html, render_markdown):
        plain = render(doc, figs)
        order = [plain.index(s) for s in ("Verdict of this trace", "Verdict matrix", "Fig. 1",
                                          "Bounds against the trace", "Admissibility conditions")]
        assert order == sorted(order), render.__name__
        assert "Evidence over" not in plain
        doc["ensemble"] = _ensemble()
        ens = render(doc, figs)
        order = [ens.index(s) for s in ("Verdict matrix", "Evidence over 20 runs", "Verdict of this trace",
                                        "Fig. 1", "Evidence over 20 runs, every verdict",
                                        "Bounds against the trace")]
        assert order == sorted(order), render.__name__
        doc["ensemble"] = None


def test_report_lists_every_registered_bound(doc, png):
    from reports import registry

    md = render_markdown(doc, [])
    section = md[md.index("## The bounds checked"):]
    for b in registry.BOUNDS:
        assert f"| {b.id} | {b.equation} | {b.applies} | {b.signal} |" in section
