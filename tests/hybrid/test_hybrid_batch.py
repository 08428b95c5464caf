"""Batched sampled-data simulation: closed forms, identity with single runs,
runs that end alone, parameters of a batch, chunks."""

import math

import numpy as np
import pytest

import hybrid
from hybrid_systems import thermostat

TS = 0.01
#: Amplification of one RK4 step of x' = -x with step TS (exact for the scheme):
#: 1 - h + h^2/2 - h^3/6 + h^4/24.
R = 1 - TS + TS ** 2 / 2 - TS ** 3 / 6 + TS ** 4 / 24


def batched_thermostat():
    """Thermostat with per-run thresholds, callbacks over a batch of runs.

    off: x' = -x, on: x' = 30 - x; heat when x <= low, cool when x >= high.
    """
    def temp(t, X, P):
        return X[:, 0]

    aut = hybrid.Automaton("th", [hybrid.Location("off"), hybrid.Location("on")], [
        hybrid.Edge("off", "on", hybrid.below(temp, lambda p: p["low"]), name="heat"),
        hybrid.Edge("on", "off", hybrid.above(temp, lambda p: p["high"]), name="cool")])

    def flow(t, X, P, M, S):
        return np.where(M == 1, 30.0 - X, -X)
    return hybrid.System(aut, flow=flow, batched=True)


def discrete_switch_times(x0, low, high, t_end):
    """Sample times of the switches of the RK4/ZOH thermostat, in closed form.

    Off from x_s: x_k = x_s R^k, heat at the first k with x_k <= low:
    k = ceil(ln(low / x_s) / ln R). On from x_s: 30 - x_k = (30 - x_s) R^k,
    cool at the first k with x_k >= high.
    """
    times, t, x, on = [], 0.0, x0, False
    while True:
        ratio = (30.0 - high) / (30.0 - x) if on else low / x
        k = math.ceil(math.log(ratio) / math.log(R) - 1e-9)
        t += k * TS
        if t > t_end:
            return times
        x = 30.0 - (30.0 - x) * R ** k if on else x * R ** k
        times.append(t)
        on = not on


SET_POINTS = [(18.0, 22.0), (15.0, 25.0), (19.0, 21.0), (10.0, 28.0)]


def test_batch_of_thermostats_switches_at_closed_form_times():
    params = [{"low": lo, "high": hi} for lo, hi in SET_POINTS]
    traces = hybrid.simulate_batch(batched_thermostat(), np.full((4, 1), 20.0), "off", (0.0, 5.0),
                                   params=params, semantics=hybrid.Sampled(ts=TS))
    assert len(traces) == 4
    for (lo, hi), tr in zip(SET_POINTS, traces):
        assert tr.status == "finished"
        want = discrete_switch_times(20.0, lo, hi, 5.0)
        got = [e.t for e in tr.events]
        assert len(got) == len(want) >= 2
        assert np.allclose(got, want, rtol=0, atol=1e-9)
        # and within one sample of the continuous-time closed form
        assert got[0] - TS <= math.log(20.0 / lo) <= got[0]
        assert got[1] - got[0] - 2 * TS <= math.log((30.0 - lo) / (30.0 - hi)) <= got[1] - got[0] + TS
        assert tr.params == {"low": lo, "high": hi}
        assert [e.edge for e in tr.events[:2]] == ["heat", "cool"]


def same_trace(a, b):
    assert a.status == b.status and a.message == b.message
    for name in ("t", "j", "x", "modes"):
        got, want = getattr(a, name), getattr(b, name)
        assert got.shape == want.shape and np.array_equal(got, want), name
    assert a.events == b.events and a.sliding == b.sliding
    assert a.params == b.params and a.zeno_detected == b.zeno_detected


@pytest.mark.parametrize("batched", [True, False])
def test_batch_member_equals_the_run_alone(batched):
    params = [{"low": lo, "high": hi} for lo, hi in SET_POINTS]
    x0 = np.array([[20.0], [26.0], [12.0], [20.5]])
    if batched:
        system = batched_thermostat()
    else:
        system = hybrid.System(thermostat())
        params = [{}] * 4
    sem = hybrid.Sampled(ts=TS)
    traces = hybrid.simulate_batch(system, x0, "off", (0.0, 3.0), params=params, semantics=sem)
    for b in range(4):
        alone = hybrid.simulate(system, x0[b], "off", (0.0, 3.0), params=params[b], semantics=sem)
        same_trace(traces[b], alone)
        assert traces[b].stats["nfev"] == alone.stats["nfev"]


def test_a_run_that_goes_non_finite_ends_alone():
    """x' = a x^2 from x = 1 blows up at t = 1/a (RK4 follows it a few steps
    past that); runs with a = 0 stay put."""
    seen = []

    def flow(t, X, P, M, S):
        seen.append((X.shape[0], tuple(P.index)))
        with np.errstate(over="ignore", invalid="ignore"):
            return P["a"][:, None] * X ** 2
    aut = hybrid.Automaton("blow", [hybrid.Location("a")])
    system = hybrid.System(aut, flow=flow, batched=True)
    params = [{"a": 0.0}, {"a": 4.0}, {"a": 0.0}]
    sem = hybrid.Sampled(ts=0.05)
    traces = hybrid.simulate_batch(system, np.ones((3, 1)), None, (0.0, 1.0), params=params, semantics=sem)
    assert [tr.status for tr in traces] == ["finished", "non_finite", "finished"]
    blown = traces[1]
    assert 0.25 < blown.t[-1] < 1.0 and np.all(np.isfinite(blown.x))    # 1/a = 0.25 s
    assert blown.x[-1, 0] > 1e3
    assert "non-finite" in blown.message
    for tr in (traces[0], traces[2]):
        assert tr.t[-1] == 1.0 and np.all(tr.x == 1.0)
    # after the blow-up the callbacks saw only the two other runs
    assert seen[-1] == (2, (0, 2))
    alone = hybrid.simulate(system, [1.0], None, (0.0, 1.0), params=params[1], semantics=sem)
    same_trace(blown, alone)
    same_trace(traces[2], hybrid.simulate(system, [1.0], None, (0.0, 1.0), params=params[2], semantics=sem))


def test_an_instantaneous_loop_ends_alone():
    def x0(t, X, P):
        return X[:, 0]

    def level(p):
        return np.where(p["loop"] > 0, -1.0, 10.0)       # x >= -1 always holds
    aut = hybrid.Automaton("loop", [hybrid.Location("a"), hybrid.Location("b")], [
        hybrid.Edge("a", "b", hybrid.above(x0, level), name="ab"),
        hybrid.Edge("b", "a", hybrid.above(x0, level), name="ba")])
    system = hybrid.System(aut, flow=lambda t, X, P, M, S: np.ones_like(X), batched=True)
    sem = hybrid.Sampled(ts=0.1, max_jumps_per_instant=5)
    traces = hybrid.simulate_batch(system, np.zeros((3, 1)), "a", (0.0, 1.0),
                                   params=[{"loop": 0}, {"loop": 1}, {"loop": 0}], semantics=sem)
    assert [tr.status for tr in traces] == ["finished", "instantaneous_loop", "finished"]
    assert "ab" in traces[1].message and len(traces[1].events) == 6
    assert traces[0].x[-1, 0] == pytest.approx(1.0, rel=1e-12)        # x' = 1 over 1 s
    # the runs that loop not: reach x = 10 never, so no events
    assert traces[0].events == [] and traces[2].events == []


def test_per_run_initial_modes_and_reduce_in_chunks():
    system = batched_thermostat()
    params = [{"low": 18.0, "high": 22.0}] * 5
    modes = [["off"], ["on"], ["off"], ["on"], ["off"]]
    sem = hybrid.Sampled(ts=TS)
    rows = []
    for chunk in hybrid.chunks(5, 2):
        rows += hybrid.simulate_batch(system, np.full((len(chunk), 1), 20.0), [modes[i] for i in chunk],
                                      (0.0, 1.0), params=[params[i] for i in chunk], semantics=sem,
                                      reduce=lambda tr: (tr.status, tr.events[0].edge))
    # from 20 off: heat first (x falls to 18); on: cool first (x rises to 22)
    assert rows == [("finished", "heat"), ("finished", "cool")] * 2 + [("finished", "heat")]
    assert [list(c) for c in hybrid.chunks(5, 2)] == [[0, 1], [2, 3], [4]]


def test_batch_params_stack_per_run_values():
    p = hybrid.BatchParams([{"a": 1.0, "v": [1, 2], "name": "x"}, {"a": 2.0, "v": [3, 4], "name": "y"}])
    assert p.n_runs == 2 and set(p) == {"a", "v", "name"}
    assert p["a"].shape == (2,) and p["v"].tolist() == [[1, 2], [3, 4]]
    assert p["name"] == ("x", "y")
    with pytest.raises(ValueError):
        p["a"][0] = 5.0                                    # read-only
    sub = p.take([1])
    assert sub["a"].tolist() == [2.0] and sub.index.tolist() == [1]
    with pytest.raises(ValueError, match="keys differ"):
        hybrid.BatchParams([{"a": 1}, {"b": 2}])


def test_batch_input_is_checked():
    system = batched_thermostat()
    with pytest.raises(ValueError, match="simulate_batch params: 1 dicts for 2 runs"):
        hybrid.simulate_batch(system, np.zeros((2, 1)), "off", (0, 1), params=[{"low": 1, "high": 2}])
    with pytest.raises(ValueError, match=r"simulate_batch x0: shape \(3,\)"):
        hybrid.simulate_batch(system, np.zeros(3), "off", (0, 1))
    with pytest.raises(ValueError, match="must be Sampled"):
        hybrid.simulate_batch(system, np.zeros((1, 1)), "off", (0, 1), params=[{"low": 1, "high": 2}],
                              semantics=hybrid.Continuous())
    with pytest.raises(hybrid.DeclarationError, match="Sampled semantics only"):
        hybrid.simulate(system, [20.0], "off", (0, 1), params={"low": 1, "high": 2})
    with pytest.raises(hybrid.DeclarationError, match="rk4"):
        hybrid.simulate_batch(system, np.zeros((1, 1)), "off", (0, 1), params=[{"low": 1, "high": 2}],
                              semantics=hybrid.Sampled(plant_method="RK45"))


def heater(plant_step=None):
    """Thermostat split into control ``u = 30`` (on) / ``0`` (off) and plant ``x' = u - x``."""
    aut = hybrid.Automaton("th", [hybrid.Location("off"), hybrid.Location("on")], [
        hybrid.Edge("off", "on", hybrid.below(lambda t, x, p: x[0], 18.0), name="heat"),
        hybrid.Edge("on", "off", hybrid.above(lambda t, x, p: x[0], 22.0), name="cool")])
    calls = {"plant": 0, "step": 0}

    def control(t, x, p, modes, sigma):
        return np.array([30.0 * modes[0]])

    def plant(t, x, p, modes, u):
        calls["plant"] += 1
        return u - x

    def step(t, h, x, p, modes, u):
        # RK4 of the linear plant in closed form: x - u shrinks by R per step
        calls["step"] += 1
        return u + (x - u) * R
    return hybrid.System(aut, control=control, plant=plant, plant_step=step if plant_step else None), calls


def test_plant_step_replaces_the_four_plant_calls():
    sem = hybrid.Sampled(ts=TS)
    sys_step, calls = heater(plant_step=True)
    tr = hybrid.simulate(sys_step, [20.0], "off", (0.0, 3.0), semantics=sem)
    n_samples = round(3.0 / TS)
    # the plant once, where simulate checks its output shape before the run
    assert calls == {"plant": 1, "step": n_samples}
    sys_plain, calls_plain = heater()
    ref = hybrid.simulate(sys_plain, [20.0], "off", (0.0, 3.0), semantics=sem)
    assert calls_plain["plant"] == 1 + 4 * n_samples
    # the closed form of RK4 and the engine's RK4 agree to rounding
    assert np.allclose(tr.x, ref.x, rtol=0, atol=1e-12)
    assert [e.t for e in tr.events] == [e.t for e in ref.events]
    # heat at the first sample with 20 R^k <= 18
    assert tr.events[0].t == pytest.approx(TS * math.ceil(math.log(18.0 / 20.0) / math.log(R)), abs=1e-12)


def test_plant_step_needs_a_plant_and_must_be_callable():
    aut = hybrid.Automaton("a", [hybrid.Location("only")], [])
    with pytest.raises(hybrid.DeclarationError, match="plant_step"):
        hybrid.System(aut, flow=lambda t, x, p, m, s: -x, plant_step=lambda *a: a[2])
    with pytest.raises(hybrid.DeclarationError, match="plant_step"):
        hybrid.System(aut, control=lambda *a: 0.0, plant=lambda *a: -a[1], plant_step=3)


@pytest.mark.parametrize("batched", [False, True])
def test_system_surfaces_replace_the_per_location_evaluation(batched):
    """A family of relays x_i' = -sign(x_i) + a_i sin t with the surfaces given
    by one System-level callback: the same trace as with the locations' own
    surface functions (sampled), and fewer surface calls."""
    calls = {"own": 0, "all": 0}

    def own(t, x, p):
        calls["own"] += 1
        return x[..., :]

    aut = hybrid.Automaton("relay", [hybrid.Location("on", surfaces=[own], surface_names=["x"])], [], copies=3)
    amp = np.array([0.5, 1.5, 0.0])

    def flow(t, x, p, modes, sigma):
        return -sigma[..., 0] + amp * np.sin(t)

    def all_surfaces(t, x, p, modes):
        calls["all"] += 1
        return np.asarray(x, dtype=float)[..., None]

    extra = {"batched": True} if batched else {}
    plain = hybrid.System(aut, flow=flow, **extra)
    given = hybrid.System(aut, flow=flow, surfaces=all_surfaces, **extra)
    x0 = np.array([[0.3, -0.2, 0.05]])
    sem = hybrid.Sampled(ts=TS, surface_tol=1e-3)
    ref = hybrid.simulate_batch(plain, x0, "on", (0.0, 2.0), semantics=sem)[0]
    own_calls = calls["own"]
    got = hybrid.simulate_batch(given, x0, "on", (0.0, 2.0), semantics=sem)[0]
    same_trace(got, ref)
    assert calls["all"] == round(2.0 / TS) and calls["own"] == own_calls
    # the relay with amplitude 1.5 > 1 leaves x = 0; the one with 0.5 chatters within one step of it
    assert abs(got.x[-1, 0]) <= TS + 1e-12 and abs(got.x[-1, 1]) > TS


@pytest.mark.parametrize("batched", [False, True])
def test_hooks_of_the_wrong_shape_are_refused_by_name(batched):
    """A plant_step or surfaces callback returning the wrong shape is refused
    at its first use, naming the callback and both shapes."""
    aut = hybrid.Automaton("relay", [hybrid.Location("on", surfaces=[lambda t, x, p: x], surface_names=["x"])], [],
                           copies=3)
    extra = {"batched": True} if batched else {}
    control = lambda t, x, p, modes, sigma: -np.asarray(sigma)[..., 0]  # noqa: E731
    plant = lambda t, x, p, modes, u: u  # noqa: E731
    bad_step = hybrid.System(aut, control=control, plant=plant, plant_step=lambda t, h, x, p, m, u: x[..., :2],
                             **extra)
    with pytest.raises(ValueError, match=r"System plant_step: returned shape .*the states have shape"):
        hybrid.simulate_batch(bad_step, np.zeros((1, 3)), "on", (0.0, 1.0), semantics=hybrid.Sampled(ts=TS))
    bad_surfaces = hybrid.System(aut, control=control, plant=plant, surfaces=lambda t, x, p, m: np.ravel(x), **extra)
    with pytest.raises(hybrid.DeclarationError, match=r"System surfaces: returned shape \(3,\).*sides have shape"):
        hybrid.simulate_batch(bad_surfaces, np.zeros((1, 3)), "on", (0.0, 1.0), semantics=hybrid.Sampled(ts=TS))
