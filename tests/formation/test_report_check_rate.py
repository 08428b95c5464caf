"""``formation report --check-rate R``: the evidence runs checked to be solutions, as in ``formation ensemble``."""

import json

from formation.cli import main

FAST = ["--semantics", "sampled", "--duration", "2", "--workers", "1", "--no-progress"]


def test_every_evidence_run_checked(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["report", "paper", *FAST, "--ensemble", "3", "--check-rate", "1", "--out", str(out)]) == 0
    chk = json.loads((out / "ensemble" / "summary.json").read_text())["solution_check"]
    # rate 1: each of the 3 runs drawn for the check (the campaign's own rule), and all are solutions
    assert chk["rate"] == 1.0 and chk["checked"] == 3 and chk["checked_runs"] == [0, 1, 2]
    assert chk["failed"] == []


def test_check_rate_outside_0_1_is_refused_before_any_run(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["report", "paper", *FAST, "--ensemble", "3", "--check-rate", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--check-rate" in err[0] and "2" in err[0] and "[0, 1]" in err[0]
    assert not out.exists()


def test_check_rate_without_evidence_is_refused(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["report", "paper", *FAST, "--ensemble", "0", "--check-rate", "1", "--out", str(out)]) == 2
    assert "--check-rate" in capsys.readouterr().err
    assert not out.exists()
