"""The README's frequencies are the committed evidence's (docs/evidence/*/summary.json).

Each behavioural sentence of the README quotes counts of an ensemble; this
test holds every quoted count equal to the summary it comes from, so that a
regenerated ensemble cannot leave the README behind.
"""

import csv
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")

#: (evidence folder, verdict id, robot or None, text of the README that quotes it)
CLAIMS = [
    ("sampled", "no_contact", None, "(500/500,\n  [0.993, 1])"),
    ("sampled", "following_z1_le_Delta", "follower[1]", "493/494 (of 500)"),
    ("sampled", "following_z1_le_Delta", "follower[2]", "498/498 (of 500)"),
    ("sampled", "zeno_none", "follower[0]", "493/500"),
    ("sampled", "zeno_none", "follower[1]", "444/500"),
    ("sampled", "zeno_none", "follower[2]", "266/500"),
    ("sampled", "eq20_gamma_envelope", "follower[0]", "5/500"),
    ("sampled", "eq20_gamma_envelope", "follower[1]", "168/500"),
    ("sampled", "eq20_gamma_envelope", "follower[2]", "480/500"),
    ("sampled", "eq11_eps_f_envelope", "follower[1]", "5/494"),
    ("sampled", "eq11_eps_f_envelope", "follower[2]", "55/498"),
    ("sampled_corrected", "zeno_none", "follower[0]", "187/200"),
    ("sampled_corrected", "zeno_none", "follower[1]", "78/200"),
    ("sampled_corrected", "zeno_none", "follower[2]", "122/200"),
    ("continuous", "no_contact", None, "(64/64)"),
    ("continuous", "following_z1_le_Delta", "follower[1]", "14/14\n  (of 64)"),
    ("continuous", "following_z1_le_Delta", "follower[2]", "56/56 (of 64)"),
    ("continuous", "eq15_eps_rdv_envelope", "follower[1]", "34/64"),
    ("continuous", "eq11_eps_f_envelope", "follower[0]", "25/64"),
    ("continuous", "eq11_eps_f_envelope", "follower[1]", "8/14 (of 64)"),
    ("continuous", "eq11_eps_f_envelope", "follower[2]", "56/56 (of 64)"),
    ("continuous", "zeno_none", "follower[0]", "64/64,\n  64/64"),
    ("continuous", "zeno_none", "follower[1]", "64/64 and 63/64"),
    ("continuous", "zeno_none", "follower[2]", "and 63/64"),
]


def _verdict(folder, vid, robot):
    summary = json.loads((ROOT / "docs" / "evidence" / folder / "summary.json").read_text())
    (v,) = [v for v in summary["verdicts"] if v["id"] == vid and v["robot"] == robot]
    return v


@pytest.mark.parametrize("folder, vid, robot, text", CLAIMS, ids=lambda c: str(c))
def test_readme_counts_are_the_evidence(folder, vid, robot, text):
    v = _verdict(folder, vid, robot)
    assert text in README
    # counted over the runs where the verdict applied
    assert f"{v['holds']}/{v['applicable']}" in text


#: Verdicts the README calls not evaluable: (folder, verdict id)
NOT_EVALUABLE = [("sampled", "conj5_z2"), ("sampled", "z2_le_Upsilon")]


@pytest.mark.parametrize("folder, vid", NOT_EVALUABLE)
def test_readme_not_evaluable_verdicts_applied_in_no_run(folder, vid):
    for i in range(3):
        v = _verdict(folder, vid, f"follower[{i}]")
        assert v["applicable"] == 0 and v["fraction"] is None and v["ci"] is None
    assert "**not evaluable** (0 of 500)" in README


def test_readme_solution_check_counts_are_the_evidence():
    summary = json.loads((ROOT / "docs" / "evidence" / "sampled" / "summary.json").read_text())
    chk = summary["solution_check"]
    assert chk["failed"] == [] and chk["rate"] == 0.1
    assert f"the {chk['checked']} runs checked are solutions" in README


def test_readme_statuses_and_closest_approaches_are_the_evidence():
    """The continuous run statuses, solution checks and closest approaches quoted in the README."""
    rows = list(csv.DictReader((ROOT / "docs" / "evidence" / "continuous" / "runs.csv").open()))
    stalled = sum(r["status"] == "stalled" for r in rows)
    finished = sum(r["status"] == "finished" for r in rows)
    assert f"**{finished}/{len(rows)} runs finish, {stalled}/{len(rows)} end `stalled`**" in README
    assert stalled + finished == len(rows)
    checked = [r for r in rows if r["solution_ok"]]
    failed = [r for r in checked if r["solution_ok"] == "false"]
    summary = json.loads((ROOT / "docs" / "evidence" / "continuous" / "summary.json").read_text())
    assert sorted(int(r["run"]) for r in failed) == summary["solution_check"]["failed"]
    assert f"picked {len(checked)} of the\n  {len(rows)} runs" in README
    assert f"{len(checked) - len(failed)} of the {len(checked)} are solutions" in README
    names = [r["run"] for r in failed]
    if names:
        named = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
        assert f"{named} {'is' if len(names) == 1 else 'are'} not" in README
        # each failed run's worst residual, or that the check's own integration did not complete
        worst = ", ".join(f"{r['run']}: {float(r['solution_residual']):.0f}" if r["solution_residual"]
                          else f"{r['run']}: ref. failed" for r in failed)
        assert f"(worst residual {worst}\n" in README
    worst_ok = max(float(r["solution_residual"]) for r in checked if r["solution_ok"] == "true")
    assert f"up to {worst_ok:.0f})" in README
    lam = 0.5
    at_lambda = sum(abs(float(r["min_separation"]) - lam) < 1e-12 for r in rows)
    assert f"in {at_lambda}/{len(rows)} runs" in README
    closest = sorted((float(r["min_separation"]), r["run"]) for r in rows)
    assert f"the smallest {closest[0][0]:.2g} m (run {closest[0][1]}" in README
