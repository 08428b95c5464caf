"""Sampled traces checked together (``verify_traces``, ``hybrid.check_solutions``) give, document for
document, what each gets checked alone (``verify_trace``): passing runs, a moved segment (zoh), a
follower moved onto another at one sample (a guard that holds and is not taken), and a mode changed
without a jump."""

import copy

import numpy as np
import pytest

import formation_model as fm
from formation_model.model import AVOIDANCE, FOLLOWING, RENDEZVOUS


@pytest.fixture(scope="module")
def traces():
    base = fm.scenario.load("paper", overrides={"duration": 8.0, "semantics": "sampled"})
    scs = [fm.scenario.with_overrides(base, {"seed": seed}) for seed in (0, 1, 2, 3)]
    return fm.simulate_batch(scs, chunk_size=len(scs))


def _altered(trace, x_change=None, modes_change=None):
    tr = copy.deepcopy(trace)
    if x_change is not None:
        x = np.array(tr.x)
        x_change(x)
        tr.x = x
    if modes_change is not None:
        modes = np.array(tr.modes)
        modes_change(modes)
        tr.modes = modes
    return tr


def _tampered(traces):
    a, b = traces[0], traces[1]
    t = np.asarray(a.t)
    i, j = np.searchsorted(t, 3.0), np.searchsorted(t, 4.0)

    def move(x):
        x[i:j, 1] += 1e-3
    # a regular sample of b where follower 0 does not avoid: put onto follower 1 (x, y at 0, 1
    # and 3, 4 of the state), its clearance is 0 and the edge to avoidance holds
    regular = np.r_[True, b.t[1:] != b.t[:-1]] & np.r_[b.t[1:] != b.t[:-1], False]
    k = int(np.flatnonzero(regular & (b.modes[:, 0] != AVOIDANCE))[10])

    def far(x):
        x[k, 0], x[k, 3] = x[k, 1], x[k, 4]

    def relabel(modes):
        modes[i:j, 2] = RENDEZVOUS if modes[i, 2] != RENDEZVOUS else FOLLOWING
    return [_altered(a, move), _altered(b, far), _altered(traces[2], modes_change=relabel), traces[3]]


def _documents(checks):
    return [c.to_dict() for c in checks]


def test_passing_runs_get_the_checks_they_get_alone(traces):
    alone = [fm.verify_trace(tr) for tr in traces]
    assert all(c.ok and c.worst_residual == 0.0 for c in alone)
    assert _documents(fm.verify_traces(traces)) == _documents(alone)


def test_failing_runs_get_the_checks_they_get_alone(traces):
    bad = _tampered(traces)
    alone = [fm.verify_trace(tr) for tr in bad]
    assert [c.ok for c in alone] == [False, False, False, True]
    assert alone[0].counts["zoh"] > 0 and alone[1].counts["guard"] > 0 and alone[2].counts["reset"] > 0
    assert _documents(fm.verify_traces(bad)) == _documents(alone)


def test_one_trace_and_no_trace(traces):
    assert _documents(fm.verify_traces(traces[:1])) == _documents([fm.verify_trace(traces[0])])
    assert fm.verify_traces([]) == []
