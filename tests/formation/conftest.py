"""Shared material of the command-line tests."""

import sys
from pathlib import Path

# The hand-worked parameter sets of the proofs tests (tests/proofs/proofs_cases.py)
# serve the `formation check` tests too: one copy of those numbers.
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "proofs"))
