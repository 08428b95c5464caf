"""End-to-end: ``reports.build_report`` on real simulations.

The command line (``formation report``/``formation zeno``: exit statuses,
``--trace`` reuse, refusals) is tested with the ``formation`` package.

Numbers asserted here come from closed forms computed in the test (eq. 11
solved by hand for a constant disturbance) or from the trace itself (its
time axis, its events), never from the report code.
"""

import json
import math
import re

import numpy as np
import pytest

import hybrid
from reports.build import build_report
from reports.verdicts import validate_verdicts

FIGURES = {"fig0_verdict_matrix", "fig1_paths", "fig2_distances", "fig3_modes", "fig4_orientation", "fig5_z2",
           "fig6_switching", "fig7_automaton"}

# One follower starts inside the following zone (z1 = 0.6 m < delta = 0.8 m,
# outside lambda = 0.5 m) heading 1 rad off the leader, which drives straight
# east at 0.3 m/s; the disturbance is held at d = 0 (chi = rand_amp = 0) with
# the bounds d_min = -0.5, d_max = 0.5.  A second follower, far away, keeps
# the scenario a family of two.
LITERAL_TOML = """
name = "literal-eq10"
base = "paper"
duration = 2.0
robots = [[-0.6, 0.0, 1.0], [2.0, 3.0, -1.5708]]
obstacles = []
[params]
d_min = -0.5
d_max = 0.5
chi = 0.0
rand_amp = 0.0
delta = [0.8, 1.0]
delta_tilde = [1.0, 1.2]
lambda = [0.5, 0.5]
Lambda = [0.7, 0.7]
"""


@pytest.fixture(scope="module")
def paper_reports(tmp_path_factory):
    out = {}
    from formation_model import scenario, simulate_scenario

    for sem, dur in (("continuous", 5.0), ("sampled", 12.0)):
        d = tmp_path_factory.mktemp(f"paper_{sem}")
        sc = scenario.load("paper", overrides={"semantics": sem, "duration": dur})
        build_report(sc, simulate_scenario(sc), d, name="paper")
        out[sem] = d
    return out


@pytest.mark.parametrize("sem", ["continuous", "sampled"])
def test_paper_report_files(paper_reports, sem):
    d = paper_reports[sem]
    assert {p.stem for p in (d / "figures").glob("*.png")} == FIGURES
    for name in ("report.html", "report.md", "verdicts.json"):
        assert (d / name).stat().st_size > 0
    assert not list(d.rglob(".*.tmp"))  # no temporary file left by the atomic writes
    doc = json.loads((d / "verdicts.json").read_text())
    validate_verdicts(doc)
    assert doc["scenario"] == "paper" and doc["semantics"] == sem and doc["status"] == "finished"
    assert doc["variants"]["denominator"] == "literal"
    # 11 bounds per follower, 3 followers
    assert len(doc["bounds"]) == 33
    assert {b["robot"] for b in doc["bounds"]} == {"follower[0]", "follower[1]", "follower[2]"}


@pytest.mark.parametrize("sem", ["continuous", "sampled"])
def test_paper_html_self_contained(paper_reports, sem):
    text = (paper_reports[sem] / "report.html").read_text()
    refs = re.findall(r"""\b(?:src|href|srcset|data)\s*=\s*['"]?([^'" >]*)""", text, flags=re.I)
    assert len(refs) == len(FIGURES)
    assert all(r.startswith("data:image/png;base64,") for r in refs)
    assert not re.search(r"https?://|url\(|@import|<link|<script", text, flags=re.I)


@pytest.mark.parametrize("sem", ["continuous", "sampled"])
def test_paper_markdown_numbers_match_verdicts(paper_reports, sem):
    d = paper_reports[sem]
    doc = json.loads((d / "verdicts.json").read_text())
    md = (d / "report.md").read_text()
    rows = {}
    for line in md.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 9 and cells[2].startswith("follower["):
            rows[(cells[0], cells[2])] = cells
    assert len(rows) == len(doc["bounds"])
    word = {True: "holds", False: "VIOLATED", None: "not applicable"}

    def num(cell):
        return None if cell == "-" else float(cell)

    for b in doc["bounds"]:
        cells = rows[(b["id"], b["robot"])]
        assert cells[3] == word[b["holds"]]
        for k, key in ((4, "margin"), (5, "first_violation_t"), (6, "applies_from"), (7, "applies_to")):
            if b[key] is None:
                assert cells[k] == "-"
            else:
                assert num(cells[k]) == pytest.approx(b[key], rel=1e-5, abs=1e-12)
    for f in FIGURES:
        assert f"](figures/{f}.png)" in md


def _eq11_hand(t, a, sem, eps0=1.0, K=5.0, rho_f=0.01, rho=0.06, ts=0.01):
    """Envelope of eq. 11 and the closed-form |eps_f| for d_2 = 0.

    With omega_L = 0 the law gives d|eps|/dt = -a (K |eps| + rho_f + rho_0),
    a = (1 + d_2)/denominator, rho_0 = eta_bar = 0.05 (omega_L_hat = 0), so
    in continuous time |eps| = (eps0 + rho/K) exp(-a K t) - rho/K until it
    reaches 0.  Sampled with a zero-order hold of period ts, the same law
    gives the geometric sequence |eps_k| = (eps0 + rho/K) (1 - a K ts)^k - rho/K
    (exact between samples too: the rate is constant over each period).
    """
    T = math.log(1 + K * eps0 / rho_f) / K
    env = np.where(t < T, (eps0 + rho_f / K) * np.exp(-K * t) - rho_f / K, 0.0)
    if sem == "continuous":
        eps = (eps0 + rho / K) * np.exp(-a * K * t) - rho / K
    else:
        eps = (eps0 + rho / K) * (1 - a * K * ts) ** np.round(t / ts) - rho / K
    return env, np.maximum(eps, 0.0)


def _literal(tmp_path, denominator, sem="continuous"):
    toml = tmp_path / "lit.toml"
    toml.write_text(LITERAL_TOML)
    from formation_model import scenario, simulate_scenario

    sc = scenario.load(str(toml), overrides={"denominator": denominator, "semantics": sem})
    trace = simulate_scenario(sc)
    out = tmp_path / f"rep_{denominator}_{sem}"
    # The joint-feasibility search takes seconds and says nothing about the trace.
    build_report(sc, trace, out, feasibility=False)
    doc = json.loads((out / "verdicts.json").read_text())
    b = {(x["id"], x["robot"]): x for x in doc["bounds"]}[("eq11_eps_f_envelope", "follower[0]")]
    return trace, b, doc


@pytest.mark.parametrize("sem", ["continuous", "sampled"])
def test_literal_eq10_violates_eq11_at_the_hand_computed_time(tmp_path, sem):
    trace, b, doc = _literal(tmp_path, "literal", sem)
    t = trace.t
    # literal denominator 1 - d_min = 1.5 with d_2 = 0: a = 1/1.5
    env, eps = _eq11_hand(t, 1 / 1.5, sem)
    early = t < 1.5  # before |eps_f| reaches 0, where the closed forms hold
    margin = (env - eps)[early]
    tol = 1e-6 if sem == "continuous" else 0.01  # the semantics' tolerance (surface_tol when sampled)
    assert b["holds"] is False
    assert b["first_violation_t"] == pytest.approx(t[early][margin < -tol][0])
    assert b["first_violation_t"] == pytest.approx(0.01)  # the first sample after the activation at t = 0
    assert b["margin"] == pytest.approx(margin.min(), abs=1e-5)
    if sem == "continuous":
        # min over t of 0.01 + 1.002 e^{-5t} - 1.012 e^{-10t/3}, at e^{-5t/3} = (1.012*10/3)/(1.002*5)
        t_star = -0.6 * math.log((1.012 * 10 / 3) / (1.002 * 5))
        m_star = 0.01 + 1.002 * math.exp(-5 * t_star) - 1.012 * math.exp(-10 * t_star / 3)
        assert b["margin"] == pytest.approx(m_star, abs=2e-4)
    assert (b["applies_from"], b["applies_to"]) == (0.0, pytest.approx(2.0))


@pytest.mark.parametrize("sem", ["continuous", "sampled"])
def test_corrected_eq10_keeps_eq11(tmp_path, sem):
    trace, b, _ = _literal(tmp_path, "corrected", sem)
    env, eps = _eq11_hand(trace.t, 1 / 0.5, sem)  # corrected denominator 1 + d_min = 0.5
    assert (env - eps).min() >= -1e-12  # the hand solution is inside the envelope
    assert b["holds"] is True
    assert b["first_violation_t"] is None
    assert b["margin"] == pytest.approx(0.0, abs=1e-6 if sem == "continuous" else 0.01)


def test_run_that_ended_early_is_reported(tmp_path):
    from formation_model import scenario, simulate_scenario

    sc = scenario.load("paper", overrides={"duration": 3.0, "semantics": "sampled"})
    full = simulate_scenario(sc)
    k = int(np.searchsorted(full.t, 1.5))
    cut = hybrid.Trace(t=full.t[:k], j=full.j[:k], x=full.x[:k], modes=full.modes[:k], agents=full.agents,
                       location_names=full.location_names, events=[e for e in full.events if e.t < 1.5],
                       sliding=[], stats=full.stats, params=full.params, semantics=full.semantics,
                       status="solver_failed", message="step size became too small at t = 1.5")
    doc = build_report(sc, cut, tmp_path / "early", name="paper", feasibility=False)
    assert doc["status"] == "solver_failed"
    html = (tmp_path / "early" / "report.html").read_text()
    assert "ended early" in html and "step size became too small at t = 1.5" in html
    md = (tmp_path / "early" / "report.md").read_text()
    assert "solver_failed" in md
    # bounds are checked on what was simulated: nothing applies past the last sample
    ends = [b["applies_to"] for b in doc["bounds"] if b["applies_to"] is not None]
    assert max(ends) == pytest.approx(full.t[k - 1])


def test_simulation_error_still_writes_a_report(tmp_path):
    from formation_model import scenario

    sc = scenario.load("paper")
    doc = build_report(sc, None, tmp_path / "err", name="paper", error="RuntimeError: boom", feasibility=False)
    assert doc["status"] == "simulation_error" and doc["bounds"] == []
    validate_verdicts(json.loads((tmp_path / "err" / "verdicts.json").read_text()))
    assert "RuntimeError: boom" in (tmp_path / "err" / "report.html").read_text()


def test_evaluate_trace_gives_the_report_verdicts(tmp_path):
    # The campaigns' per-run call (derived from the run record) and the
    # report (derived from the scenario) must agree bound for bound.
    from formation_model import scenario, signals, simulate_scenario
    from reports import registry

    sc = scenario.load("paper", overrides={"duration": 8.0, "semantics": "sampled"})
    trace = simulate_scenario(sc)
    doc = build_report(sc, trace, tmp_path / "r", name="paper", feasibility=False)
    checks = registry.evaluate_trace(trace)
    assert [c.result.to_dict() for c in checks] == doc["bounds"]
    assert [c.result.to_dict() for c in registry.evaluate_trace(trace, signals(trace))] == doc["bounds"]
    for c, b in zip(checks, doc["bounds"]):
        assert (c.id, c.robot, c.holds) == (b["id"], b["robot"], b["holds"])
        assert c.robustness == (math.inf if b["margin"] is None else b["margin"])
    assert doc["ensemble"] is None and doc["provenance"]["package"] == "formation-hybrid"
