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
    ("sampled", "zeno_none", "follower[0]", "486/500"),
    ("sampled", "zeno_none", "follower[1]", "444/500"),
    ("sampled", "zeno_none", "follower[2]", "245/500"),
    ("sampled", "eq20_gamma_envelope", "follower[0]", "5/500"),
    ("sampled", "eq20_gamma_envelope", "follower[1]", "157/500"),
    ("sampled", "eq20_gamma_envelope", "follower[2]", "474/500"),
    ("sampled", "eq11_eps_f_envelope", "follower[1]", "14/500"),
    ("sampled", "eq11_eps_f_envelope", "follower[2]", "49/500"),
    ("continuous", "finished", None, "**87/100 runs finish**"),
    ("continuous", "no_contact", None, "(100/100, [0.96, 1]"),
    ("continuous", "eq15_eps_rdv_envelope", "follower[1]", "8/100"),
    ("continuous", "eq11_eps_f_envelope", "follower[0]", "3/100"),
    ("continuous", "eq11_eps_f_envelope", "follower[1]", "37/100"),
    ("continuous", "eq11_eps_f_envelope", "follower[2]", "69/100"),
    ("continuous", "eq20_gamma_envelope", "follower[0]", "6/100"),
    ("continuous", "eq20_gamma_envelope", "follower[1]", "51/100"),
    ("continuous", "eq20_gamma_envelope", "follower[2]", "87/100"),
    ("continuous", "zeno_none", "follower[0]", "95/100"),
    ("continuous", "zeno_none", "follower[1]", "81/100"),
    ("continuous", "zeno_none", "follower[2]", "65/100"),
]


def _verdict(folder, vid, robot):
    summary = json.loads((ROOT / "docs" / "evidence" / folder / "summary.json").read_text())
    (v,) = [v for v in summary["verdicts"] if v["id"] == vid and v["robot"] == robot]
    return v


@pytest.mark.parametrize("folder, vid, robot, text", CLAIMS, ids=lambda c: str(c))
def test_readme_counts_are_the_evidence(folder, vid, robot, text):
    v = _verdict(folder, vid, robot)
    assert text in README
    assert f"{v['holds']}/{v['runs']}" in text


def test_readme_statuses_and_closest_approaches_are_the_evidence():
    """The continuous run statuses and closest approaches quoted in the README."""
    rows = list(csv.DictReader((ROOT / "docs" / "evidence" / "continuous" / "runs.csv").open()))
    stalled = sum(r["status"] == "stalled" for r in rows)
    assert f"**{stalled}/{len(rows)} end `stalled`**" in README
    assert stalled + sum(r["status"] == "finished" for r in rows) == len(rows)
    lam = 0.5
    at_lambda = sum(abs(float(r["min_separation"]) - lam) < 1e-12 for r in rows)
    assert f"in {at_lambda}/{len(rows)} runs" in README
    closest = sorted((float(r["min_separation"]), r["run"]) for r in rows)
    assert f"{closest[0][0] * 1e3:.2f} mm, run {closest[0][1]}" in README
