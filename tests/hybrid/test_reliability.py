"""Bad declarations and inputs are refused before any work, naming what is
wrong; runs that cannot progress end with a status; trace files are checked."""

import json
import re

import numpy as np
import pytest

import hybrid
import hybrid.engine
from hybrid_systems import relay, temperature, thermostat


def one_location(flow, name="a"):
    return hybrid.Automaton("aut", [hybrid.Location(name, flow=flow)])


# ---------------------------------------------------------------------------- declarations


def test_flow_of_the_wrong_shape_is_refused_at_the_start_naming_the_location():
    calls = []

    def flow(t, x, p):
        calls.append(t)
        return [1.0]                         # a 3-D state: numpy would broadcast this
    aut = hybrid.Automaton("aut", [hybrid.Location("ok", flow=lambda t, x, p: np.zeros(3)),
                                   hybrid.Location("broken", flow=flow)])
    for sem in (hybrid.Continuous(), hybrid.Sampled()):
        with pytest.raises(hybrid.DeclarationError, match=r"location 'broken'.*shape \(1,\).*\(3,\)"):
            hybrid.simulate(aut, [0.0, 0.0, 0.0], "ok", (0.0, 1.0), semantics=sem)
    assert calls == [0.0, 0.0]               # probed once at t0, never integrated


def test_x0_of_the_wrong_length_names_x0():
    ball = one_location(lambda t, x, p: [x[1], -9.81])
    with pytest.raises(ValueError, match="simulate x0: a state of length 1 is too short"):
        hybrid.simulate(ball, [1.0], "a", (0.0, 1.0))
    with pytest.raises(hybrid.DeclarationError, match=r"returned shape \(2,\).*state has shape \(3,\)"):
        hybrid.simulate(ball, [1.0, 0.0, 0.0], "a", (0.0, 1.0))


@pytest.mark.parametrize("level, rule", [(float("nan"), "must be finite"), (float("inf"), "must be finite"),
                                         ("abc", "must be a number"), ([0.0, np.nan], "must be finite")])
def test_atom_levels_must_be_finite_numbers(level, rule):
    with pytest.raises(ValueError, match=rule):
        hybrid.below(temperature, level)
    with pytest.raises(ValueError, match=rule):
        hybrid.above(temperature, level)


def test_declaration_arguments_are_checked():
    loc = hybrid.Location("a", flow=lambda t, x, p: [0.0])
    with pytest.raises(hybrid.DeclarationError, match=r"copies: 2.5 must be an integer"):
        hybrid.Automaton("f", [loc], copies=2.5)
    with pytest.raises(hybrid.DeclarationError, match=r"priority: 'high' must be an integer"):
        hybrid.Edge("a", "a", hybrid.below(temperature, 0.0), priority="high")
    with pytest.raises(hybrid.DeclarationError, match="reset"):
        hybrid.Edge("a", "a", hybrid.below(temperature, 0.0), reset=3.0)
    assert hybrid.Automaton("f", [loc], copies=2.0).copies == 2
    with pytest.raises(ValueError, match=r"simulate mode0: 0 must be a location name"):
        hybrid.simulate(thermostat(), [20.0], 0, (0.0, 1.0))
    with pytest.raises(ValueError, match=r"simulate mode0: 'hot' is not a location"):
        hybrid.simulate(thermostat(), [20.0], "hot", (0.0, 1.0))


@pytest.mark.parametrize("kwargs, rule", [
    ({"rtol": 10}, r"Continuous.rtol: 10 must lie in"),
    ({"rtol": 1e-20}, r"Continuous.rtol: 1e-20 must lie in"),
    ({"atol": -1.0}, r"Continuous.atol: -1.0 must be a finite number > 0"),
    ({"max_jumps_per_instant": 2.5}, "must be an integer >= 1"),
    ({"max_nfev_per_second": 0.0}, "max_nfev_per_second"),
    ({"max_crawl_evals": 0}, "max_crawl_evals: 0 must be an integer >= 1"),
    ({"rtol": "1e-6"}, "must be a number")])
def test_solver_options_outside_sane_ranges_are_refused(kwargs, rule):
    with pytest.raises(ValueError, match=rule):
        hybrid.Continuous(**kwargs)


def test_sampled_options_are_checked():
    with pytest.raises(ValueError, match=r"Sampled.rtol: 10"):
        hybrid.Sampled(rtol=10)
    with pytest.raises(ValueError, match=r"Sampled.substeps: 1.5 must be an integer"):
        hybrid.Sampled(substeps=1.5)


# ---------------------------------------------------------------------------- runs that cannot progress


def test_a_crawling_solver_ends_as_solver_failed():
    """x' = -1e6 (x - cos t) is stiff: explicit RK45 needs ~1e6 steps per
    simulated second; Radau follows x = cos t with a few hundred evaluations."""
    aut = one_location(lambda t, x, p: [-1e6 * (x[0] - np.cos(t))])
    budget = 1e4
    tr = hybrid.simulate(aut, [0.0], "a", (0.0, 10.0),
                         semantics=hybrid.Continuous(rtol=1e-6, atol=1e-9, max_nfev_per_second=budget))
    assert tr.status == "solver_failed"
    assert "work budget exceeded" in tr.message and "max_nfev_per_second=10000" in tr.message
    assert tr.stats["nfev"] <= budget * (10.0 + 1.0) + 20
    stiff = hybrid.simulate(aut, [0.0], "a", (0.0, 10.0), semantics=hybrid.Continuous(
        method="Radau", rtol=1e-6, atol=1e-9, max_nfev_per_second=budget))
    assert stiff.status == "finished"
    assert stiff.x[-1, 0] == pytest.approx(np.cos(10.0), abs=1e-5)


def test_a_collapsed_step_ends_as_stalled_long_before_the_work_budget():
    """x' = -1e12 (x - cos t): explicit RK45 is stable only for steps below
    ~3e-12 s, so 1e-6 s of simulated time costs ~2e6 evaluations. The run ends
    as 'stalled' after max_crawl_evals evaluations, far below what the
    default work budget (1e5 per simulated second) would allow."""
    aut = one_location(lambda t, x, p: [-1e12 * (x[0] - np.cos(t))])
    tr = hybrid.simulate(aut, [0.0], "a", (0.0, 10.0), semantics=hybrid.Continuous())
    limit = hybrid.Continuous().max_crawl_evals
    assert tr.status == "stalled"
    assert "the solver crawls" in tr.message and "step size collapsed" in tr.message
    assert "sliding on: nothing" in tr.message
    assert limit < tr.stats["nfev"] <= limit + 20
    # max_crawl_evals=None leaves it to the work budget
    budget = hybrid.simulate(aut, [0.0], "a", (0.0, 10.0), semantics=hybrid.Continuous(
        max_crawl_evals=None, max_nfev_per_second=3 * limit))
    assert budget.status == "solver_failed" and budget.stats["nfev"] > 3 * limit
    # simulated time advanced by less than the crawl span
    assert tr.t[-1] < hybrid.engine.CRAWL_RTOL
    # the same system with a stiff method is not a crawl
    ok = hybrid.simulate(aut, [0.0], "a", (0.0, 1.0), semantics=hybrid.Continuous(method="Radau"))
    assert ok.status == "finished" and ok.x[-1, 0] == pytest.approx(np.cos(1.0), abs=1e-6)


def test_no_time_progress_ends_as_stalled_naming_the_events(monkeypatch):
    """A root finder that keeps returning the segment's start (injected)."""
    real = hybrid.engine.solve_ivp
    stops = []

    def stuck(fun, t_span, y0, events=None, **kw):
        sol = real(fun, (t_span[0], t_span[0] + 1e-3), y0, **kw)
        sol.t, sol.y = np.array([t_span[0]]), np.asarray(y0, dtype=float)[:, None]
        sol.t_events = [np.array([t_span[0]])] + [np.array([])] * (len(events) - 1)
        sol.status = 1
        stops.append(t_span[0])
        return sol
    monkeypatch.setattr(hybrid.engine, "solve_ivp", stuck)
    tr = hybrid.simulate(thermostat(), [20.0], "off", (0.0, 1.0))
    assert tr.status == "stalled" and "stalled" in hybrid.STATUSES
    assert f"no time progress: {hybrid.engine.MAX_STALLS} events in a row at t=0.0" in tr.message
    assert "th:atom temperature <= 18" in tr.message
    assert len(stops) == hybrid.engine.MAX_STALLS + 1


def test_spurious_surface_roots_end_as_stalled_naming_the_surface(monkeypatch):
    """A root finder that reports a root of the relay's surface ``x`` every
    microsecond while ``x`` stays near 1 (injected; the crawl of issue 12,
    where a surface far steeper than the state's error control had roots on
    the solver's interpolant only): every stop keeps the side and changes
    nothing. From the second such stop of the same surface on, the restart
    takes the solver's step at the root as its first step."""
    real = hybrid.engine.solve_ivp
    calls = []

    def spurious(fun, t_span, y0, events=None, **kw):
        first_step = kw.pop("first_step", None)
        sol = real(fun, (t_span[0], t_span[0] + 1e-6), y0, **kw)
        sol.t_events = [np.array([sol.t[-1]])] + [np.array([])] * (len(events) - 1)
        sol.status = 1
        calls.append((first_step, sol.t[-1] - sol.t[-2]))
        return sol
    monkeypatch.setattr(hybrid.engine, "solve_ivp", spurious)
    tr = hybrid.simulate(relay(0.5), [1.0], "on", (0.0, 1.0))
    n = hybrid.engine.MAX_IDLE_STOPS
    assert tr.status == "stalled"
    assert f"no progress: {n} events in a row changed nothing" in tr.message
    assert "(last: relay:surface x)" in tr.message
    t_end = float(re.search(r"up to t=([0-9.e+-]+)", tr.message).group(1))
    assert t_end == pytest.approx((n + 1) * 1e-6, rel=1e-9)
    assert len(calls) == n + 1
    assert calls[0][0] is None and calls[1][0] is None
    assert all(calls[k][0] == calls[k - 1][1] for k in range(2, n + 1))
    assert not tr.events and not tr.sliding


def test_progress_shows_simulated_time_with_four_digits(capsys):
    hybrid.simulate(thermostat(), [20.0], "off", (0.0, 1.0 / 3.0), progress=True)
    err = capsys.readouterr().err
    shown = re.findall(r"t=([0-9.e+-]+)/([0-9.e+-]+) s", err)
    assert shown, err
    assert all(len(a.replace(".", "").lstrip("0")) <= 4 and b == "0.3333" for a, b in shown)
    hybrid.simulate(thermostat(), [20.0], "off", (0.0, 1.0 / 3.0), progress=True,
                    semantics=hybrid.Sampled(ts=0.001))
    err = capsys.readouterr().err
    assert re.search(r"t=[0-9.]+/0.3333 s", err), err


# ---------------------------------------------------------------------------- trace files


@pytest.fixture
def saved(tmp_path):
    tr = hybrid.simulate(thermostat(), [20.0], "off", (0.0, 1.0))
    path = tmp_path / "t.npz"
    tr.save(path)
    return path


def rewrite(path, change_meta=None, **arrays):
    with np.load(path) as data:
        content = {k: data[k] for k in data.files}
    meta = json.loads(str(content["meta"]))
    if change_meta:
        change_meta(meta)
    content["meta"] = np.array(json.dumps(meta))
    content.update(arrays)
    np.savez(path, **content)


def test_saved_trace_loads_back(saved):
    tr = hybrid.Trace.load(saved)
    assert tr.status == "finished" and tr.events[0].edge == "heat"


@pytest.mark.parametrize("change, arrays, message", [
    (lambda m: m.pop("stats"), {}, r"lacks the fields \['stats'\]"),
    (lambda m: m.update(status="exploded"), {}, "status 'exploded' is not one of"),
    (lambda m: m.update(agents=["th", "other"], location_names=[["off", "on"]] * 2), {},
     "modes has 1 columns for 2 agents"),
    (lambda m: m["events"][0].update(agent="ghost"), {}, "names agent 'ghost'"),
    (lambda m: m["events"][0].pop("edge"), {}, "must have exactly the fields"),
    (lambda m: m.update(message="done"), {}, "a finished run says 'reached t=<end>'"),
])
def test_inconsistent_metadata_is_refused(saved, change, arrays, message):
    rewrite(saved, change, **arrays)
    with pytest.raises(hybrid.TraceFormatError, match=message):
        hybrid.Trace.load(saved)


def test_inconsistent_arrays_are_refused(saved):
    with np.load(saved) as data:
        t, x, modes = data["t"], data["x"], data["modes"]
    cases = [({"t": np.stack([t, t], axis=1)}, r"array t has shape .* it must be 1-D"),
             ({"modes": np.full_like(modes, 2)}, r"mode indices of agent 'th' range over \[2, 2\]"),
             ({"x": np.full_like(x, np.nan)}, "x holds .* non-finite values"),
             ({"t": t[::-1].copy()}, "non-decreasing")]
    for arrays, message in cases:
        rewrite(saved, None, **arrays)
        with pytest.raises(hybrid.TraceFormatError, match=message):
            hybrid.Trace.load(saved)
        rewrite(saved, None, t=t, x=x, modes=modes)


def test_a_trace_cut_short_but_claiming_finished_is_refused(saved):
    with np.load(saved) as data:
        content = {k: data[k] for k in data.files}
    k = content["t"].size // 2
    meta = json.loads(str(content["meta"]))
    meta["events"] = [e for e in meta["events"] if e["t"] <= content["t"][k - 1]]
    np.savez(saved, t=content["t"][:k], j=content["j"][:k], x=content["x"][:k],
             modes=content["modes"][:k], meta=np.array(json.dumps(meta)))
    with pytest.raises(hybrid.TraceFormatError, match=r"claims to have reached t=1.0 .* cut short"):
        hybrid.Trace.load(saved)


def test_random_bytes_are_refused_without_a_pickle_hint(tmp_path):
    path = tmp_path / "noise.npz"
    path.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(hybrid.TraceFormatError) as info:
        hybrid.Trace.load(path)
    assert "pickle" not in str(info.value) and "not a readable hybrid trace" in str(info.value)
    np.save(tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
    with pytest.raises(hybrid.TraceFormatError) as info:
        hybrid.Trace.load(tmp_path / "obj.npy")
    assert "pickle" not in str(info.value)


def test_a_sampled_run_too_large_for_memory_is_refused_with_the_estimate():
    aut = one_location(lambda t, x, p: [0.0, 0.0, 0.0])
    # 1e9 s at 0.01 s: 1e11 samples x 5 numbers x 8 bytes = 4e12 bytes = 4e12 / 2**30 = 3725 GiB
    with pytest.raises(ValueError, match=r"1e\+11 samples .* about 3.73e\+03 GiB"):
        hybrid.simulate(aut, [0.0, 0.0, 0.0], "a", (0.0, 1e9), semantics=hybrid.Sampled())
    with pytest.raises(ValueError, match=r"inf samples"):
        hybrid.simulate(aut, [0.0, 0.0, 0.0], "a", (0.0, 1e308), semantics=hybrid.Sampled())
    small = hybrid.Sampled(max_memory_bytes=1e4)     # 201 samples x 5 x 8 = 8040 bytes fit
    assert hybrid.simulate(aut, [0.0] * 3, "a", (0.0, 2.0), semantics=small).status == "finished"
    with pytest.raises(ValueError, match="simulate_batch: 2 run"):
        hybrid.simulate_batch(aut, np.zeros((2, 3)), "a", (0.0, 2.0), semantics=small)
