"""The solution check's residual is the local error, not the flow's amplification of it.

``tests/data/paper_continuous_45.85.npz`` is a stretch of the continuous
``paper`` trace (14 samples, 45.85-45.94 s, the engine's own output): a triple
sliding (follower 0 and 2 on ``eps_f``, follower 1 on its avoidance gate)
while follower 1's meeting point is a few centimetres from it, where
``gamma_bar`` of eq. 18 turns fast with the position. Predicted ten samples
ahead from one sample (the windows of 10 the check used before), the trace
is off by about 1.6e3 units of ``atol + rtol |x|``; predicted sample by
sample, by about 1e2. Two facts, independent of the check's verdict, say
that the first number measures the flow and not the trace:

- the reference is converged: the same prediction at reference tolerances
  1e-7 (the check's default, a tenth of the trace's) and 1e-9 agrees to
  1 % (to 1e-11 too, when written, in 45 s instead of 1 s);
- the flow amplifies: moving the window's first state by one unit of
  tolerance in one component moves the prediction ten samples on by about
  a thousand units (950-1260 for follower 1's position and heading when
  written).

So a solver whose every step is within tolerance (the only error an
adaptive solver controls) produces such a trace; the check's default is the
local error (``hybrid.verify.DEFAULT_WINDOW = 1``).
"""

import dataclasses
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
    assert check.counts["side"] == check.counts["guard"] == check.counts["reset"] == 0, check.message
    return check.worst_residual


def test_the_default_check_is_sample_by_sample_and_passes(stretch):
    assert hybrid.verify.DEFAULT_WINDOW == 1
    check = formation_model.verify_trace(stretch)
    assert check.ok, check.message
    assert check.tolerances["window"] == 1
    assert check.worst_residual < 200.0


def test_ten_samples_ahead_the_residual_is_the_flows_amplification(stretch):
    local = _worst(stretch, window=1)
    ahead = _worst(stretch, window=10)
    assert ahead > 5 * local                      # 1.6e3 against 1.1e2 when written
    # the reference itself is converged (not the checker's error)
    fine = _worst(stretch, window=10, ref_rtol=1e-9, ref_atol=1e-9)
    assert fine == pytest.approx(ahead, rel=0.01)
    # one unit of tolerance at the first sample moves the prediction 10
    # samples on by far more than one unit (follower 1's position and heading,
    # components 1, 4, 7 of the state: x, y, theta of each follower in turn)
    rtol, atol = stretch.semantics["rtol"], stretch.semantics["atol"]
    gains = []
    for c in (1, 4, 7):
        x = stretch.x.copy()
        x[0, c] += atol + rtol * abs(x[0, c])
        gains.append(abs(_worst(dataclasses.replace(stretch, x=x), window=10) - ahead))
    assert min(gains) > 300.0, gains
