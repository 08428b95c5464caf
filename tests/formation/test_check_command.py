"""``formation check``: exit statuses and output (moved from tests/proofs/test_cli.py)."""

import io
import json

import proofs
import pytest
from proofs.params import ParameterError
from proofs_cases import CORRECTED, admissible, section4

from formation.cli import main
from formation.commands.check import write_check


def test_exit_1_and_contradictions_on_section4():
    out = io.StringIO()
    assert write_check(proofs.check(section4(), CORRECTED), False, out) == 1
    text = out.getvalue()
    # section 4 gives rho_rdv = 0.1 < rho_1 = 2 and lambda = 0.5 < t_ca v_max (docs/design.md §9).
    assert "rho_rdv_eq13" in text and "NOT feasible" in text
    assert "lambda_gt_tca_vmax[0]" in text


def test_exit_0_on_admissible_json():
    out = io.StringIO()
    assert write_check(proofs.check(admissible(), CORRECTED), True, out) == 0
    doc = json.loads(out.getvalue())
    assert all(c["holds"] for c in doc["conditions"])
    assert doc["feasibility"]["feasible"]


def test_unusable_parameters_raise_for_the_cli():
    with pytest.raises(ParameterError):
        proofs.check({"K_f": 1.0}, {})


def test_parameter_error_maps_to_exit_2(monkeypatch, capsys):
    # docs/design.md §12: ParameterError is documented as exit 2.
    def refuse(params, variants):
        raise ParameterError("K_f", -1.0, "must be > 0")

    monkeypatch.setattr(proofs, "check", refuse)
    assert main(["check", "paper"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("formation check: error:") and "K_f" in err[0]


def test_json_is_valid_for_huge_values(capsys):
    # issue 11: v_max = 1e308 made non-finite intermediate values and no output at all.
    rc = main(["check", "paper", "--set", "v_max=1e308", "--json"])
    assert rc in (0, 1)
    json.loads(capsys.readouterr().out, parse_constant=_refuse_constant)


def _refuse_constant(token):
    # json.loads accepts NaN/Infinity by default; RFC 8259 does not.
    raise AssertionError(f"invalid JSON token {token}")
