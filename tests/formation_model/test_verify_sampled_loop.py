"""Rule 4's comparisons taken at once equal the sample-by-sample loop they replaced (issue 19).

``hybrid.verify._check_sampled`` compares every instant of a sampled trace
with its hold step as arrays. The reference here is the loop it replaced,
written out instant by instant: the same violations in the same order and
the same segments, on a ``paper`` run with jumps and on copies altered where
each comparison bites (a state, a mode, a sample time, a held jump count),
with the hold pass of the honest trace (so the residuals are the alterations').
"""

import copy
import math

import numpy as np
import pytest

import formation_model as fm
from formation_model.simulation import system_of_trace
from hybrid import verify


@pytest.fixture(scope="module")
def trace():
    sc = fm.scenario.load("paper", overrides={"duration": 12.0})
    tr = fm.simulate_scenario(sc, semantics="sampled")
    assert tr.events                    # segments of several jump counts
    return tr


def _loop(system, trace, sem, viol, rel, owners, refs, urgency):
    """The comparisons instant by instant, as hybrid.verify made them before issue 19."""
    t, j, x, modes = trace.t, trace.j, trace.x, trace.modes
    ts, t0 = float(sem["ts"]), float(t[0])
    starts, ends = verify._instants(t)
    for args in urgency:
        viol.add(*args)
    t_end = float(t[-1])
    segs, cur = [], None
    for g, a in enumerate(starts.tolist()):
        k_t = min(t0 + g * ts, t_end) if g else t0
        if t[a] != k_t and not (abs(t[a] - k_t) <= 1e-9 * ts):
            viol.add("zoh", t[a], None, f"sample {a} at t={float(t[a])!r} is not on the grid t0 + {g} ts = {k_t!r}")
        if not g:
            continue
        p, ref = ends[g - 1], refs[g - 1]
        res = np.abs(x[a] - ref) / (rel * (1.0 + np.abs(ref)))
        comp = int(np.argmax(res)) if np.isfinite(res).all() else int(np.argmax(~np.isfinite(res)))
        r = float(res[comp]) if np.isfinite(res[comp]) else math.inf
        if j[a] != j[p] or not np.array_equal(modes[a], modes[p]):
            viol.add("zoh", t[a], None, f"regular sample {a}: jump count or modes differ from the held ones")
        if r > 1.0:
            viol.add("zoh", t[a], verify._owner(system, owners, comp),
                     f"regular sample {a}: differs from the hold step from t={float(t[p])!r} by "
                     f"{abs(float(x[a][comp]) - float(ref[comp])):.3g} at x[{comp}] "
                     f"(residual {r:.3g} zoh_tol (1 + |x|))")
        if cur is None or cur["j"] != int(j[a]):
            if cur is not None:
                segs.append(verify._seg(cur))
            cur = {"start": float(t[p]), "j": int(j[a]), "n": 1, "worst": 0.0, "wt": float(t[p]),
                   "comp": None, "agent": None, "cause": "hold"}
        cur["n"] += 1
        cur["end"] = float(t[a])
        if r > cur["worst"]:
            cur.update(worst=r, wt=float(t[a]), comp=comp, agent=verify._owner(system, owners, comp))
    if cur is not None:
        segs.append(verify._seg(cur))
    return segs


def _alterations(tr):
    t = np.asarray(tr.t)
    a = int(np.searchsorted(t, 3.0))      # a stretch without jumps

    def state(x, m, tt, j):
        x[a, 1] += 1e-9
        x[a + 40:a + 60, 4] *= 1.0 + 1e-6
    def mode(x, m, tt, j):
        m[a + 7, 0] = (m[a + 7, 0] + 1) % 3
    def time(x, m, tt, j):
        tt[a:] += 1e-6
    def jump_count(x, m, tt, j):
        j[a + 11] += 1
    def non_finite(x, m, tt, j):
        x[a + 3, 2] = np.nan
    return [None, state, mode, time, jump_count, non_finite]


@pytest.mark.parametrize("k", range(6), ids=["honest", "state", "mode", "time", "jump_count", "non_finite"])
def test_comparisons_at_once_equal_the_loop(trace, k):
    system, owners = system_of_trace(trace)
    sem = dict(trace.semantics)
    cb = verify._Callbacks(system, trace.params)
    starts, ends = verify._instants(trace.t)
    refs, urgency = verify._hold_pass(system, trace, cb, sem, starts, ends)
    tr = copy.deepcopy(trace)
    change = _alterations(trace)[k]
    if change is not None:
        x, m, tt, j = (np.array(a) for a in (tr.x, tr.modes, tr.t, tr.j))
        change(x, m, tt, j)
        tr.x, tr.modes, tr.t, tr.j = x, m, tt, j
    owners = None if owners is None else np.asarray(owners, dtype=int)
    got, want = verify._Violations(), verify._Violations()
    segs = verify._check_sampled(system, tr, cb, sem, got, verify.ZOH_TOL, owners, held=(refs, urgency))
    ref_segs = _loop(system, tr, sem, want, verify.ZOH_TOL, owners, refs, urgency)
    assert segs == ref_segs
    assert got.items == want.items and got.counts == want.counts
    assert (sum(got.counts.values()) == 0) == (change is None)
