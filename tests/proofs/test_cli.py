"""check_command: exit status and output."""
import io
import json

import pytest

from proofs.cli import check_command
from proofs.params import ParameterError

from proofs_cases import CORRECTED, admissible, section4


def test_exit_1_and_contradictions_on_section4():
    out = io.StringIO()
    assert check_command(section4(), CORRECTED, False, out) == 1
    text = out.getvalue()
    assert "rho_rdv_eq13" in text and "NOT feasible" in text
    assert "lambda_gt_tca_vmax[0]" in text


def test_exit_0_on_admissible_json():
    out = io.StringIO()
    assert check_command(admissible(), CORRECTED, True, out) == 0
    doc = json.loads(out.getvalue())
    assert all(c["holds"] for c in doc["conditions"])
    assert doc["feasibility"]["feasible"]


def test_unusable_input_raises_for_the_caller():
    with pytest.raises(ParameterError):
        check_command({"K_f": 1.0}, {}, False, io.StringIO())
