"""``formation check --certify``, ``--verify-certificate`` and ``formation sweep --pave`` (docs/certify.md)."""

import csv
import json

import pytest

from formation.cli import main
from proofs.certify import fpu_restored

with fpu_restored():   # codac's import switches the processor to upward rounding
    pytest.importorskip("codac")


def test_certify_paper_is_proven_infeasible_and_its_certificate_checks(tmp_path, capsys):
    out = tmp_path / "cert"
    assert main(["check", "paper", "--certify", "--out", str(out)]) == 1
    text = capsys.readouterr().out
    assert "INFEASIBLE, proven" in text and "rho_rdv_eq13" in text
    assert "rho_1_le_speed_gap        nowhere" in text
    summary = json.loads((out / "certify.json").read_text())
    assert summary["verdict"] == "infeasible" and summary["leaves"]["outside"] >= 1
    assert main(["check", "--verify-certificate", str(out / "certificate.json")]) == 0
    assert "verdict infeasible confirmed" in capsys.readouterr().out


def test_verify_certificate_fails_with_exit_1_on_a_tampered_box(tmp_path, capsys):
    out = tmp_path / "cert"
    assert main(["check", "paper", "--certify", "--free", "rho_rdv=0.001:10", "--free", "rho_1=0.001:1",
                 "--condition", "rho_rdv_eq13", "--out", str(out)]) == 0
    doc = json.loads((out / "certificate.json").read_text())
    assert doc["verdict"] == "feasible"
    doc["witness"]["rho_rdv"] = 0.01      # far below eq. 13's line
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    capsys.readouterr()
    assert main(["check", "--verify-certificate", str(bad)]) == 1
    assert "NOT verified" in capsys.readouterr().out


@pytest.mark.parametrize("argv, words", [
    (["--free", "nope=0:1"], "--free nope"),
    (["--free", "kappa=0.5:0.1"], "LO must be below HI"),
    (["--free", "kappa=0:inf"], "finite"),
    (["--resolution", "0"], "(0, 1]"),
    (["--resolution", "1e-6", "--free", "k=0.1:0.9", "--free", "lambda=0.1:5", "--free", "delta=0.5:2"],
     "above the limit"),
    (["--condition", "nope"], "unknown condition id"),
])
def test_bad_certify_inputs_are_one_line_exit_2(capsys, argv, words):
    assert main(["check", "paper", "--certify", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and err[0].startswith("formation check: error:")


def test_unused_name_is_a_warning(capsys):
    main(["check", "paper", "--certify", "--free", "K_rdv=0.1:10", "--condition", "kappa_gt_0"])
    assert "formation: warning: K_rdv: no kept condition depends on it" in capsys.readouterr().err


def test_certify_options_without_certify_and_garbage_certificate(tmp_path, capsys):
    assert main(["check", "paper", "--resolution", "0.1"]) == 2
    assert "--certify only" in capsys.readouterr().err
    bad = tmp_path / "x.json"
    bad.write_text("{")
    assert main(["check", "--verify-certificate", str(bad)]) == 2
    assert "not JSON" in capsys.readouterr().err


def test_missing_codac_is_one_line_naming_the_extra(monkeypatch, capsys):
    import builtins

    real = builtins.__import__

    def no_codac(name, *args, **kw):
        if name == "codac":
            raise ImportError("no codac")
        return real(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_codac)
    assert main(["check", "paper", "--certify"]) == 2
    err = capsys.readouterr().err
    assert "formation-hybrid[certify]" in err and len(err.strip().splitlines()) == 1


def test_sweep_pave_writes_paving_csv_and_figure(tmp_path, capsys):
    out = tmp_path / "pave"
    assert main(["sweep", "paper", "--pave", "rho_1=0:4", "--pave", "rho_rdv=0:4", "--resolution", "0.02",
                 "--condition", "rho_rdv_eq13", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "paving.csv").open()))
    classes = {r["class"] for r in rows}
    assert classes == {"inside", "outside", "boundary"}
    for r in rows:   # eq. 13: rho_rdv > 1.2 + rho_1 at section 4's values
        lo_gap = float(r["rho_rdv_lo"]) - float(r["rho_1_hi"])
        hi_gap = float(r["rho_rdv_hi"]) - float(r["rho_1_lo"])
        if r["class"] == "inside":
            assert lo_gap > 1.2
        elif r["class"] == "outside":
            assert hi_gap <= 1.2 and r["condition"] == "rho_rdv_eq13"
    assert (out / "paving.png").stat().st_size > 10_000
    assert main(["check", "--verify-certificate", str(out / "certificate.json")]) == 0


def test_sweep_pave_needs_two_names(tmp_path, capsys):
    assert main(["sweep", "paper", "--pave", "rho_1=0:4", "--out", str(tmp_path / "p")]) == 2
    assert "exactly twice" in capsys.readouterr().err
