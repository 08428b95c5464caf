"""The solution check's residual is the local error, not the flow's amplification of it.

``tests/data/paper_continuous_45.85.npz`` is a stretch of the continuous
``paper`` trace (14 samples, 45.85-45.94 s, the output of the engine of
then): a triple sliding (follower 0 and 2 on ``eps_f``, follower 1 on its
avoidance gate) while follower 1's meeting point is a few centimetres from
it, where ``gamma_bar`` of eq. 18 turns fast with the position.

Predicted ten samples ahead from one sample (the windows of 10 the check
used before), the trace is off by many times what it is off predicted
sample by sample: 1643 against 109 units of ``atol + rtol |x|`` when
written, with the rates of order 2 of :mod:`hybrid.filippov`, where the
reference was converged (1e-7 and 1e-11 agreed to 1 %) and one unit of
tolerance at the window's start moved the prediction ten samples on by
950-1260 units; with the rates of order 4, 631 against 66 at the reference
tolerance 1e-7 and 1426 against 111 at 1e-9. A solver whose every step is
within tolerance (the only error an adaptive solver controls) produces
such a trace; the check's default is the local error
(``hybrid.verify.DEFAULT_WINDOW = 1``).

Rule 6 (a sliding motion lies on its surface), added later, rejects the
stretch: from 45.91 s follower 1 "slides" on its gate at ``s = -1.71``.
"""

from pathlib import Path

import pytest

import formation_model
import hybrid

DATA = Path(__file__).resolve().parents[1] / "data" / "paper_continuous_45.85.npz"


@pytest.fixture(scope="module")
def stretch():
    return hybrid.Trace.load(DATA)


def _worst(trace, **options):
    check = formation_model.verify_trace(trace, factor=1e12, **options)
    assert check.counts["guard"] == check.counts["reset"] == 0, check.message
    return check.worst_residual


def test_the_default_check_is_sample_by_sample(stretch):
    assert hybrid.verify.DEFAULT_WINDOW == 1
    check = formation_model.verify_trace(stretch)
    assert check.tolerances["window"] == 1
    # sample by sample every residual is within the bound
    assert check.counts["residual"] == 0 and check.worst_residual < 200.0, check.message
    # but the stretch is not a solution: follower 1 "slides" on its gate at
    # s = -1.71 from 45.91 s, about 2e3 units of tolerance off it (rule 6,
    # added after the stretch was stored: the engine of then, whose order-2
    # differences let sliding motions drift off their surfaces)
    off = [v for v in check.violations if v.kind == "side"]
    assert not check.ok and off and all(v.agent == "follower[1]" and "gate_ca" in v.detail for v in off)
    assert min(v.t for v in off) == pytest.approx(45.91)


def test_ten_samples_ahead_the_residual_is_many_times_the_local_error(stretch):
    for ref in ({}, {"ref_rtol": 1e-9, "ref_atol": 1e-9}):
        local = _worst(stretch, window=1, **ref)
        ahead = _worst(stretch, window=10, **ref)
        assert ahead > 5 * local, (ref, local, ahead)     # 631 / 66 and 1426 / 111 when written
