"""The registry's margins of many followers at once equal each bound's own check.

:func:`reports.registry.margins` reduces the bounds declared by an
``Upper`` together instead of one ``check_upper_bound`` per follower and
bound (issue 19); a campaign's row is made of these two numbers, so they
must be the check's, value for value and sign for sign. The followers come
from a short sampled ``paper`` run, then are altered where the reduction
could differ: a signal that is not a number, margins of zero of both signs,
a parameter set without ``Upsilon_i``, a follower that never leaves a mode.
"""

import dataclasses

import numpy as np
import pytest

import proofs
from formation_model import scenario, signals, simulate_scenario
from reports import registry
from reports.checks import tolerances_for


@pytest.fixture(scope="module")
def followers():
    sc = scenario.load("paper", overrides={"duration": 20.0, "semantics": "sampled"})
    trace = simulate_scenario(sc)
    derived = proofs.check(trace.params, trace.params.get("variants"), lemmas=False, feasibility=False).derived
    return registry.followers_of(trace.t, signals(trace), list(trace.agents), trace.params, derived,
                                 tolerances=tolerances_for(trace.semantics))


def _assert_same(followers):
    got = registry.margins(followers)
    for f, per_bound in zip(followers, got):
        for b, (holds, margin) in zip(registry.BOUNDS, per_bound):
            c = b.check(f)
            # repr: the same value, type and sign of zero (runs.csv writes -0.0 and 0.0 differently)
            assert (repr(holds), repr(margin)) == (repr(c.holds), repr(c.margin)), (f.robot, b.id)


def test_margins_are_the_checks(followers):
    kinds = {b.applies for f in followers for b in registry.BOUNDS if b.check(f).holds is not None}
    assert {"following", "rendezvous", "avoidance", "run", "parameters"} <= kinds
    _assert_same(followers)


def test_signal_not_a_number_is_a_violation(followers):
    f = followers[0]
    eps_f, z1 = f.eps_f.copy(), f.z1.copy()
    eps_f[f.following[0].first + 1] = np.nan
    z1[-1] = np.inf
    bad = dataclasses.replace(f, eps_f=eps_f, z1=z1)
    _assert_same([bad, *followers[1:]])
    assert registry.margins([bad])[0][0] == (False, -np.inf)


def test_zero_margin_takes_the_sign_of_the_first_zero_in_time(followers):
    # min_separation checks -clearance <= -max(lambda - t_ca v_max, 0): with lambda small the bound is -0.0,
    # and a clearance of -0.0 gives the margin -0.0, one of +0.0 the margin +0.0
    f = dataclasses.replace(followers[1], lam=0.0)
    index = [b.id for b in registry.BOUNDS].index("min_separation")
    for first, then in ((-0.0, 0.0), (0.0, -0.0)):
        clearance = np.full(f.t.shape, 1.0)
        clearance[5], clearance[9] = first, then
        g = dataclasses.replace(f, clearance=clearance)
        _assert_same([g])
        assert repr(registry.margins([g])[0][index][1]) == repr(-0.0 if np.signbit(first) else 0.0)


def test_bounds_that_never_apply(followers):
    f = followers[2]
    mode_less = dataclasses.replace(f, Upsilon=float("nan"), following=[], avoidance=[])
    _assert_same([mode_less])
    got = dict(zip((b.id for b in registry.BOUNDS), registry.margins([mode_less])[0]))
    assert got["z2_le_Upsilon"] == got["conj5_z2"] == got["eq11_eps_f_envelope"] == (None, None)
