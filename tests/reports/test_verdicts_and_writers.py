"""verdicts.json schema, atomic writes, HTML and Markdown writers on a synthetic document."""

import os
import re

import pytest

from hybrid.atomic import atomic_write_json, atomic_write_text
from reports.content import ReportFigure, fmt
from reports.html import render_html, write_html
from reports.markdown import write_markdown
from reports.verdicts import VerdictsSchemaError, validate_verdicts, write_verdicts


def test_valid_document_passes(doc):
    validate_verdicts(doc)


@pytest.mark.parametrize(
    "mutate, where",
    [
        (lambda d: d.pop("bounds"), "$.bounds: missing"),
        (lambda d: d["bounds"][0].pop("first_violation_t"), "$.bounds[0].first_violation_t: missing"),
        (lambda d: d["bounds"][1].update(margin="0.4"), "$.bounds[1].margin"),
        (lambda d: d["bounds"][1].update(margin=True), "$.bounds[1].margin"),
        (lambda d: d["bounds"][1].update(margin=float("nan")), "non-finite"),
        (lambda d: d["bounds"][2].update(margin=1.0), "margin must be null"),
        (lambda d: d["bounds"][1].update(first_violation_t=2.0), "first_violation_t must be null"),
        (lambda d: d.update(semantics="hybrid"), "$.semantics"),
        (lambda d: d.update(schema_version=2), "$.schema_version"),
        (lambda d: d["zeno"].pop("agents"), "$.zeno.agents"),
        (lambda d: d["admissibility"][0].update(holds="no"), "$.admissibility[0].holds"),
    ],
)
def test_schema_deviations_are_named(doc, mutate, where):
    mutate(doc)
    with pytest.raises(VerdictsSchemaError, match=re.escape(where)):
        validate_verdicts(doc)


def test_invalid_document_is_not_written(tmp_path, doc):
    p = tmp_path / "verdicts.json"
    write_verdicts(p, doc)
    before = p.read_text()
    doc["status"] = 3
    with pytest.raises(VerdictsSchemaError):
        write_verdicts(p, doc)
    assert p.read_text() == before


def test_atomic_write_leaves_no_temporary_file(tmp_path):
    atomic_write_text(tmp_path / "a" / "x.txt", "one")
    atomic_write_text(tmp_path / "a" / "x.txt", "two")
    assert (tmp_path / "a" / "x.txt").read_text() == "two"
    assert os.listdir(tmp_path / "a") == ["x.txt"]
    with pytest.raises(ValueError):
        atomic_write_json(tmp_path / "a" / "y.json", {"v": float("inf")})
    assert os.listdir(tmp_path / "a") == ["x.txt"]


def test_fmt():
    assert fmt(None) == "-"
    assert fmt(True) == "yes"
    assert fmt(-0.03125) == "-0.03125"
    assert fmt(1 / 3) == "0.333333"
    assert fmt([1.25, 1.5]) == "[1.25, 1.5]"


def test_html_is_self_contained(tmp_path, doc, png):
    figs = [ReportFigure("fig_a", "A figure", "caption <b>", png)]
    p = write_html(tmp_path / "report.html", doc, figs)
    text = p.read_text()
    # no reference to anything outside the file
    refs = re.findall(r"""(?:src|href)\s*=\s*['"]([^'"]*)['"]""", text, flags=re.I)
    assert refs and all(r.startswith("data:image/png;base64,") for r in refs)
    assert "http" not in text.lower().replace("http-equiv", "")
    assert "<link" not in text and "@import" not in text and "url(" not in text
    # text is escaped
    assert "caption &lt;b&gt;" in text
    # verdict on top, before the first table
    assert text.index("Verdict") < text.index("<table")
    # the violated bound is announced with its first violation time
    assert "VIOLATED" in text and "t = 0.01 s" in text


def test_early_end_is_announced(doc, png):
    doc["status"] = "zeno"
    doc["message"] = "events accumulate near t = 3.2"
    text = render_html(doc, [])
    assert "ended early" in text and "events accumulate near t = 3.2" in text


def test_markdown_writes_figures_and_matches_numbers(tmp_path, doc, png):
    figs = [ReportFigure("fig_a", "A figure", "caption", png)]
    md = write_markdown(tmp_path, doc, figs).read_text()
    assert (tmp_path / "figures" / "fig_a.png").read_bytes() == png
    assert "](figures/fig_a.png)" in md
    rows = [line for line in md.splitlines() if line.startswith("| eq11_eps_f_envelope |")]
    cells = [c.strip() for c in rows[0].strip("|").split("|")]
    # id, equation, robot, verdict, margin, first violation, from, to
    assert cells[3] == "VIOLATED"
    assert float(cells[4]) == -0.03125
    assert float(cells[5]) == 0.01
    assert (float(cells[6]), float(cells[7])) == (0.0, 4.0)
    na = [line for line in md.splitlines() if line.startswith("| eq20_gamma_envelope |")][0]
    assert "not applicable" in na


def test_verdict_line_names_earliest_trace_violation_not_parameter(doc):
    from reports.content import verdict_lines

    doc["bounds"].append({"id": "lambda_gt_tca_vmax", "equation": "section 3.4", "robot": "f1", "holds": False,
                          "margin": -2.0, "first_violation_t": 0.0, "applies_from": 0.0, "applies_to": 4.0,
                          "kind": "parameter"})
    validate_verdicts(doc)
    line = dict((topic, text) for topic, text, _ in verdict_lines(doc))["Bounds"]
    assert line.startswith("1 hold, 2 violated, 1 not applicable")
    assert "earliest violation on the trace: eq11_eps_f_envelope (eq. 11) for f1 at t = 0.01 s" in line
    assert "violated by the parameters: lambda_gt_tca_vmax" in line
