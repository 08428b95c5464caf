"""Sampled versus continuous semantics of one declaration; statuses."""

import math

import numpy as np
import pytest

import hybrid


def integrator():
    """x' = u with u = -x: a control law and a plant."""
    return hybrid.Automaton("int", [hybrid.Location(
        "run", control=lambda t, x, p: -p["k"] * x[0], flow=lambda t, x, p, u: [u])])


def test_zero_order_hold_matches_discrete_solution():
    ts, k = 0.1, 2.0
    tr = hybrid.simulate(integrator(), [1.0], "run", (0.0, 1.0), params={"k": k},
                         semantics=hybrid.Sampled(ts=ts))
    # ZOH on x' = u: x_{n+1} = x_n (1 - k ts), exact for RK4 with constant u
    n = np.arange(11)
    assert np.allclose(tr.t, n * ts)
    assert np.allclose(tr.x[:, 0], (1 - k * ts) ** n, rtol=1e-12)
    cont = hybrid.simulate(integrator(), [1.0], "run", (0.0, 1.0), params={"k": k})
    assert cont.x[-1, 0] == pytest.approx(math.exp(-k), rel=1e-8)


def test_instantaneous_loop_is_reported_with_its_edges():
    always = hybrid.above(lambda t, x, p: x[0], -1.0)
    aut = hybrid.Automaton("loop", [hybrid.Location("a", flow=lambda t, x, p: [0.0]),
                                    hybrid.Location("b", flow=lambda t, x, p: [0.0])],
                           [hybrid.Edge("a", "b", always, name="ab"), hybrid.Edge("b", "a", always, name="ba")])
    tr = hybrid.simulate(aut, [0.0], "a", (0.0, 1.0), semantics=hybrid.Continuous(max_jumps_per_instant=10))
    assert tr.status == "instantaneous_loop"
    assert "ab" in tr.message and "ba" in tr.message
    assert len(tr.events) == 11
    cands = hybrid.zeno_candidates(aut)
    assert [c["verdict"] for c in cands] == ["candidate"]   # one atom, no gap


def test_two_guards_crossing_in_one_solver_step():
    """x' = 1: two edges with thresholds 0.5 and 0.5 + 1e-6, one big RK step."""
    def pos(t, x, p):
        return x[0]
    aut = hybrid.Automaton("two", [hybrid.Location(n, flow=lambda t, x, p: [1.0]) for n in "abc"],
                           [hybrid.Edge("a", "b", hybrid.above(pos, 0.5)),
                            hybrid.Edge("b", "c", hybrid.above(pos, 0.5 + 1e-6))])
    tr = hybrid.simulate(aut, [0.0], "a", (0.0, 1.0))
    assert [e.edge for e in tr.events] == ["a->b", "b->c"]
    assert tr.events[0].t == pytest.approx(0.5, rel=1e-12)
    assert tr.events[1].t == pytest.approx(0.5 + 1e-6, rel=1e-12)


def test_simultaneous_events_handled_in_agent_order():
    def pos(t, x, p):
        return x
    fam = hybrid.Automaton("f", [hybrid.Location("a"), hybrid.Location("b")],
                           [hybrid.Edge("a", "b", hybrid.above(pos, 1.0))], copies=2)
    sys = hybrid.System(fam, flow=lambda t, x, p, m, s: np.ones(2))
    tr = hybrid.simulate(sys, [0.0, 0.0], "a", (0.0, 2.0))
    assert [e.agent for e in tr.events] == ["f[0]", "f[1]"]
    assert tr.events[0].t == tr.events[1].t == pytest.approx(1.0, rel=1e-12)
    assert tr.events[1].j == 2


def test_non_finite_flow_ends_with_status():
    aut = hybrid.Automaton("bad", [hybrid.Location("a", flow=lambda t, x, p: [np.nan if t > 0.5 else 1.0])])
    tr = hybrid.simulate(aut, [0.0], "a", (0.0, 1.0))
    assert tr.status == "non_finite"
    assert np.all(np.isfinite(tr.x)) and tr.t[-1] <= 0.5 + 1e-12


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_blow_up_ends_with_status():
    aut = hybrid.Automaton("blow", [hybrid.Location("a", flow=lambda t, x, p: [x[0] ** 2])])
    tr = hybrid.simulate(aut, [1.0], "a", (0.0, 2.0))       # x = 1/(1-t) blows up at t = 1
    assert tr.status in ("solver_failed", "non_finite")
    assert tr.t[-1] < 1.0 and np.all(np.isfinite(tr.x))
    sampled = hybrid.simulate(aut, [1.0], "a", (0.0, 2.0), semantics=hybrid.Sampled(ts=0.1))
    assert sampled.status == "non_finite" and np.all(np.isfinite(sampled.x))


def test_chattering_without_hysteresis_in_sampled_time():
    def pos(t, x, p):
        return x[0]
    aut = hybrid.Automaton("relay", [
        hybrid.Location("up", control=lambda t, x, p: 1.0, flow=lambda t, x, p, u: [u]),
        hybrid.Location("down", control=lambda t, x, p: -1.0, flow=lambda t, x, p, u: [u])],
        [hybrid.Edge("up", "down", hybrid.above(pos, 0.0)), hybrid.Edge("down", "up", hybrid.below(pos, 0.0))])
    tr = hybrid.simulate(aut, [-0.05], "up", (0.0, 1.0), semantics=hybrid.Sampled(ts=0.01))
    rep = hybrid.analyze_switching(tr)
    assert rep.agents["relay"].verdict == "chattering"
    assert rep.agents["relay"].chattering_edges == [["down->up", "up->down"]]
    assert rep.agents["relay"].dwell_min == pytest.approx(0.01)
    assert [c["verdict"] for c in hybrid.zeno_candidates(aut)] == ["candidate"]


@pytest.mark.parametrize("kwargs,field", [
    (dict(t_span=(1.0, 0.0)), "t_span"),
    (dict(x0=[np.nan]), "x0"),
    (dict(mode0="nowhere"), "mode0"),
])
def test_bad_input_names_the_field(kwargs, field):
    args = dict(system=integrator(), x0=[1.0], mode0="run", t_span=(0.0, 1.0), params={"k": 1.0})
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        hybrid.simulate(**args)


def test_semantics_validate_their_fields():
    with pytest.raises(ValueError, match="sliding"):
        hybrid.Continuous(sliding="magic")
    with pytest.raises(ValueError, match="ts"):
        hybrid.Sampled(ts=-1.0)
