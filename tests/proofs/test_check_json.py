"""formation check: paper conditions are reported with margins (exit 1), JSON valid for every input."""
import io
import json
from contextlib import redirect_stdout

import pytest

import proofs

from proofs_cases import admissible


def _cli(argv):
    from formation.cli import main  # the command line package on top (docs/design.md §1)
    out = io.StringIO()
    with redirect_stdout(out):
        code = main(argv)
    return code, out.getvalue()


def test_kappa_above_one_is_reported_not_refused():
    # formation check paper --set kappa=1.5: exit 1 (a condition fails), not 2 (bad input)
    code, text = _cli(["check", "paper", "--set", "kappa=1.5"])
    assert code == 1
    row = next(line for line in text.splitlines() if line.startswith("kappa_lt_1 "))
    cells = row.split()
    assert cells[-1] == "NO" and float(cells[-2]) == pytest.approx(1 - 1.5)  # hand: margin 1 - kappa
    assert "kappa_lt_1" in text.splitlines()[-1]                             # listed among the failures


def test_json_is_valid_and_flags_non_finite_numbers():
    p = {**admissible(), "v_max": 1e308}
    res = proofs.check(p, None, feasibility=False)
    text = res.to_json()
    doc = json.loads(text)                     # strict JSON: no NaN/Infinity tokens
    assert "NaN" not in text and "Infinity" not in text
    # 1e308 * (1 + d_max) overflows: v_max (1 + d_max) > ... and t_ca v_max are inf
    flagged = doc["nonfinite"]
    assert flagged and all(isinstance(path, str) for path in flagged)
    for path in flagged:                        # every flagged path holds null
        node = doc
        for part in path.split("/"):
            node = node[int(part)] if isinstance(node, list) else node[part]
        assert node is None
    assert proofs.check(admissible(), None, feasibility=False).to_dict()["nonfinite"] == []


def test_cli_json_for_huge_speed_bound_is_valid():
    code, text = _cli(["check", "paper", "--set", "v_max=1e308", "--json"])
    assert code in (0, 1)
    doc = json.loads(text)
    assert isinstance(doc["nonfinite"], list) and doc["nonfinite"]
