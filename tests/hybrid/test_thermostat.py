"""Thermostat with hysteresis: switching times are logarithms."""

import math

import numpy as np
import pytest

import hybrid
from hybrid_systems import rel_err, thermostat


def expected_switches(x0, n):
    """off: x = x0 e^{-t} reaches 18 after ln(x0/18); on: 30 - x = 12 e^{-t}
    reaches 22 after ln(12/8); off again from 22 to 18 after ln(22/18)."""
    t = [math.log(x0 / 18.0)]
    for k in range(1, n):
        t.append(t[-1] + (math.log(12.0 / 8.0) if k % 2 else math.log(22.0 / 18.0)))
    return np.array(t)


def test_continuous_switching_times():
    tr = hybrid.simulate(thermostat(), [20.0], "off", (0.0, 5.0))
    assert tr.status == "finished"
    times = np.array([e.t for e in tr.events])
    assert rel_err(times[:6], expected_switches(20.0, 6)) < 1.0
    assert [e.edge for e in tr.events[:3]] == ["heat", "cool", "heat"]
    rep = tr.zeno.agents["th"]
    assert rep.verdict == "none"
    assert rep.dwell_min == pytest.approx(math.log(22 / 18), rel=1e-7)


def test_sampled_switches_at_first_sample_after_crossing():
    ts = 0.01
    tr = hybrid.simulate(thermostat(), [20.0], "off", (0.0, 1.0), semantics=hybrid.Sampled(ts=ts))
    first = tr.events[0].t
    assert first == pytest.approx(math.ceil(math.log(20 / 18) / ts) * ts, abs=1e-12)
    assert tr.events[0].predicate == "sample"


def test_guard_true_at_start_is_taken_at_once():
    tr = hybrid.simulate(thermostat(), [17.0], "off", (0.0, 0.1))
    assert tr.events[0].t == 0.0 and tr.events[0].predicate == "initial"
    assert tr.mode_names("th")[-1] == "on"
    # heating from 17: 30 - x = 13 e^{-t}
    assert tr.x[-1, 0] == pytest.approx(30 - 13 * math.exp(-0.1), rel=1e-8)


def test_static_hysteresis_gap():
    assert hybrid.zeno_candidates(thermostat(18.0, 22.0)) == []
    cands = hybrid.zeno_candidates(thermostat(20.0, 20.0))
    assert len(cands) == 1 and cands[0]["verdict"] == "candidate"
    assert sorted(cands[0]["cycle"]) == ["cool", "heat"]


def test_graph():
    g = thermostat().graph
    assert set(g.nodes) == {"off", "on"}
    assert g.edges["off", "on", "heat"]["label"] == "temperature <= 18"
    assert g.number_of_edges() == 2


def test_two_agent_system_switches_at_different_times():
    a = thermostat(name="a")
    b = hybrid.Automaton("b", [
        hybrid.Location("off", flow=lambda t, x, p: [0.0, -2.0 * x[1]]),
        hybrid.Location("on", flow=lambda t, x, p: [0.0, 30.0 - x[1]]),
    ], [hybrid.Edge("off", "on", hybrid.below(lambda t, x, p: x[1], 18.0), name="heat")])
    # agent a reads x[0], its flow returns the whole state: pad it
    a_padded = hybrid.Automaton("a", [
        hybrid.Location(loc.name, flow=(lambda f: lambda t, x, p: [f(t, x, p)[0], 0.0])(loc.flow))
        for loc in a.locations], a.edges)
    sys = hybrid.System([a_padded, b])
    tr = hybrid.simulate(sys, [20.0, 20.0], "off", (0.0, 0.2))
    by_agent = {e.agent: e.t for e in tr.events}
    assert by_agent["a"] == pytest.approx(math.log(20 / 18), rel=1e-8)
    assert by_agent["b"] == pytest.approx(math.log(20 / 18) / 2, rel=1e-8)
    assert list(tr.mode_names("b")[-1:]) == ["on"]


def test_family_of_thermostats_with_array_levels():
    lows = np.array([18.0, 19.0, 10.0])

    def temps(t, x, p):
        return x

    fam = hybrid.Automaton("th", [hybrid.Location("off"), hybrid.Location("on")],
                           [hybrid.Edge("off", "on", hybrid.below(temps, lows), name="heat")], copies=3)

    def flow(t, x, p, modes, sigma):
        return np.where(modes == 1, 30.0 - x, -x)

    tr = hybrid.simulate(hybrid.System(fam, flow=flow), [20.0, 20.0, 20.0], "off", (0.0, 0.5))
    times = {e.agent: e.t for e in tr.events}
    assert set(times) == {"th[0]", "th[1]"}       # th[2] needs ln(20/10) > 0.5
    assert times["th[0]"] == pytest.approx(math.log(20 / 18), rel=1e-8)
    assert times["th[1]"] == pytest.approx(math.log(20 / 19), rel=1e-8)


def test_family_of_one_copy_with_array_functions():
    """A family with copies=1 whose functions still return arrays of shape (1,)."""
    fam = hybrid.Automaton("th", [
        hybrid.Location("off", surfaces=[lambda t, x, p: x - 19.0]), hybrid.Location("on")],
        [hybrid.Edge("off", "on", hybrid.below(lambda t, x, p: x, np.array([18.0])), name="heat")],
        copies=1)
    def flow(t, x, p, modes, sigma):
        return np.where(modes == 1, 30.0 - x, -x)

    tr = hybrid.simulate(hybrid.System(fam, flow=flow), [20.0], "off", (0.0, 0.2))
    assert tr.events[0].t == pytest.approx(math.log(20 / 18), rel=1e-8)
