"""hybrid.check_solution: honest traces pass, altered ones fail with the named rule.

The honest traces are first held to closed forms (so the trace under test is
known to be a solution by something other than the engine and the checker),
then altered by stated amounts; each alteration must be reported with the
kind of violation and the time it was made at.
"""

import dataclasses
import math

import numpy as np
import pytest

import hybrid
from hybrid_systems import bouncing_ball, relay, thermostat

G, E = 9.81, 0.8


def altered(trace, **changes):
    """A copy of ``trace`` with some fields replaced (arrays copied first)."""
    fields = {f.name: getattr(trace, f.name) for f in dataclasses.fields(trace)}
    fields.update(t=trace.t.copy(), x=trace.x.copy(), j=trace.j.copy(), modes=trace.modes.copy())
    fields.update(changes)
    return hybrid.Trace(**fields)


def kinds(check):
    return {v.kind for v in check.violations}


@pytest.fixture(scope="module")
def ball_system():
    return bouncing_ball()


@pytest.fixture(scope="module")
def ball_trace(ball_system):
    return hybrid.simulate(ball_system, [1.0, 0.0], "fly", (0.0, 2.5), params={"g": G, "e": E})


def test_ball_trace_is_a_solution(ball_system, ball_trace):
    tr = ball_trace
    # the trace itself against the closed form: first impact at sqrt(2 h0 / g)
    t1 = math.sqrt(2.0 / G)
    assert tr.events[0].t == pytest.approx(t1, rel=1e-8)
    first = tr.j == 0
    assert np.allclose(tr.x[first, 0], 1.0 - G * tr.t[first] ** 2 / 2, rtol=0, atol=1e-9)
    check = hybrid.check_solution(ball_system, tr)
    assert check.ok, check.message
    assert check.worst_residual < 10.0          # honest: well inside the bound of 100
    assert check.n_samples == tr.t.size
    assert check.n_segments >= len(tr.events) + 1
    assert check.factor == 100.0
    assert check.semantics == "continuous"


def test_ball_segment_altered_by_1e3_is_a_residual_violation(ball_system, ball_trace):
    tr = ball_trace
    seg = np.flatnonzero(tr.j == 2)             # the third flight
    assert seg.size > 3
    x = tr.x.copy()
    x[seg[1:], 0] += 1e-3                       # its states after the post-jump sample
    check = hybrid.check_solution(ball_system, altered(tr, x=x))
    assert not check.ok
    residual = [v for v in check.violations if v.kind == "residual"]
    assert residual
    t_seg = tr.t[seg]
    assert all(t_seg[1] <= v.t <= t_seg[-1] for v in residual)
    # 1e-3 in units of atol + rtol |x| (1e-11 + 1e-9 * O(1)): about 1e6
    worst = max(s.worst_residual for s in check.segments if s.j == 2)
    assert worst > 1e5
    # the pre-jump sample of the next event was moved too: its guard no longer holds
    assert "guard" in kinds(check)


def test_ball_post_jump_state_altered_is_a_reset_violation(ball_system, ball_trace):
    tr = ball_trace
    ev = tr.events[1]
    post = int(np.flatnonzero(tr.j == ev.j)[0])
    x = tr.x.copy()
    x[post, 1] *= 1.0 + 1e-6
    check = hybrid.check_solution(ball_system, altered(tr, x=x))
    bad = [v for v in check.violations if v.kind == "reset"]
    assert len(bad) == 1 and bad[0].t == ev.t and bad[0].agent == "ball"
    assert "bounce" in bad[0].detail


def test_zeno_trace_is_checked_up_to_its_end(ball_system):
    tr = hybrid.simulate(ball_system, [1.0, 0.0], "fly", (0.0, 10.0), params={"g": G, "e": E})
    assert tr.status == "zeno"
    check = hybrid.check_solution(ball_system, tr)
    assert check.ok, check.message
    assert check.status == "zeno" and "checked up to" in check.message


def test_thermostat_event_moved_where_the_guard_does_not_hold():
    th = thermostat()
    tr = hybrid.simulate(th, [20.0], "off", (0.0, 3.0), semantics=hybrid.Continuous(rtol=1e-10, atol=1e-12))
    assert hybrid.check_solution(th, tr).ok
    ev = tr.events[0]
    # the closed form of "off" from 20: x = 20 e^-t; heat at ln(20/18)
    assert ev.t == pytest.approx(math.log(20.0 / 18.0), rel=1e-9)
    post = int(np.flatnonzero(tr.j == ev.j)[0])
    pre = post - 1
    t_new = 0.5 * (tr.t[pre - 1] + ev.t)        # earlier, between the previous sample and the event
    x_new = 20.0 * math.exp(-t_new)             # there x > 18: "heat" does not hold
    t, x = tr.t.copy(), tr.x.copy()
    t[pre] = t[post] = t_new
    x[pre, 0] = x[post, 0] = x_new
    events = [dataclasses.replace(ev, t=t_new)] + tr.events[1:]
    check = hybrid.check_solution(th, altered(tr, t=t, x=x, events=events))
    guard = [v for v in check.violations if v.kind == "guard"]
    assert guard and guard[0].t == t_new and guard[0].agent == "th" and "heat" in guard[0].detail


@pytest.mark.parametrize("amplitude, x0, t_end, n_slides", [(0.5, 1.0, 5.0, 1), (1.5, 0.2, 7.0, 3)])
def test_sliding_relay_is_a_solution(amplitude, x0, t_end, n_slides):
    sys = relay(amplitude)
    tr = hybrid.simulate(sys, [x0], "on", (0.0, t_end))
    assert len(tr.sliding) == n_slides
    check = hybrid.check_solution(sys, tr)
    assert check.ok, check.message
    assert any(s.sliding == ("relay:x",) for s in check.segments)
    # sample by sample the unit is atol + rtol |x| of two neighbouring
    # samples, the solver's own scale: at the located return to x = 0 that is
    # ~atol, and the interpolated root's 1.4e-10 is 13.7 of them
    assert check.worst_residual < 20.0


def test_relay_sign_flipped_inside_a_segment_is_a_side_violation():
    sys = relay(1.5)
    tr = hybrid.simulate(sys, [0.2], "on", (0.0, 7.0))
    first, second = tr.sliding[0], tr.sliding[1]
    # after the first exit the motion is on the + side: x = 1.5 (cos t_e - cos t) - (t - t_e)
    t_e = math.asin(2.0 / 3.0)
    assert first.end == pytest.approx(t_e, rel=1e-8)
    inside = np.flatnonzero((tr.t > first.end + 0.5) & (tr.t < second.start - 0.5))
    k = int(inside[len(inside) // 2])
    assert tr.x[k, 0] == pytest.approx(1.5 * (math.cos(t_e) - math.cos(tr.t[k])) - (tr.t[k] - t_e), abs=1e-8)
    x = tr.x.copy()
    x[k, 0] = -x[k, 0]                          # on the - side, without a crossing stop
    check = hybrid.check_solution(sys, altered(tr, x=x))
    side = [v for v in check.violations if v.kind == "side"]
    assert side and side[0].t == tr.t[k] and side[0].agent == "relay" and "'x'" in side[0].detail


def test_sliding_family_is_a_solution():
    b = np.array([0.0, 0.5, -0.5, 0.9])
    fam = hybrid.Automaton("relay", [hybrid.Location("on", surfaces=[lambda t, x, p: x], surface_names=["x"])],
                           copies=4)
    sys = hybrid.System(fam, flow=lambda t, x, p, m, s: -s[:, 0] + np.asarray(p["b"]))
    x0 = np.array([1.0, 0.5, 2.0, 0.25])
    tr = hybrid.simulate(sys, x0, "on", (0.0, 5.0), params={"b": b.tolist()},
                         semantics=hybrid.Continuous(rtol=1e-10, atol=1e-12))
    starts = sorted(iv.start for iv in tr.sliding)
    assert starts == pytest.approx(sorted(x0 / (1 - b)), rel=1e-9)
    check = hybrid.check_solution(sys, tr)
    assert check.ok, check.message


def test_boundary_layer_relay_is_a_solution():
    sys = relay(0.5)
    tr = hybrid.simulate(sys, [1.0], "on", (0.0, 3.0),
                         semantics=hybrid.Continuous(sliding="boundary_layer", boundary_width=1e-2))
    check = hybrid.check_solution(sys, tr)
    assert check.ok, check.message


def rk4_decay(h):
    """One classical RK4 step of x' = -x multiplies x by this (closed form)."""
    return 1.0 - h + h ** 2 / 2 - h ** 3 / 6 + h ** 4 / 24


def test_sampled_thermostat_passes_and_a_sample_altered_by_1e6_fails():
    th = thermostat()
    ts = 0.01
    tr = hybrid.simulate(th, [20.0], "off", (0.0, 2.0), semantics=hybrid.Sampled(ts=ts))
    # independent of both codes: the first samples follow the RK4 factor of x' = -x
    k_heat = int(np.flatnonzero(tr.t == tr.events[0].t)[0])
    assert np.allclose(tr.x[1:k_heat, 0], 20.0 * rk4_decay(ts) ** np.arange(1, k_heat), rtol=1e-13, atol=0)
    check = hybrid.check_solution(th, tr)
    assert check.ok, check.message
    assert check.semantics == "sampled" and check.worst_residual <= 1.0
    k = 57
    assert tr.t[k - 1] < tr.t[k] < tr.t[k + 1]  # a regular sample without a jump around it
    x = tr.x.copy()
    x[k, 0] += 1e-6
    check = hybrid.check_solution(th, altered(tr, x=x))
    zoh = [v for v in check.violations if v.kind == "zoh"]
    # the altered sample does not follow from the previous one, nor the next from it
    assert [v.t for v in zoh] == [tr.t[k], tr.t[k + 1]]
    assert check.worst_residual > 1e3


def test_sampled_batched_system_with_a_skipped_jump_fails_urgency():
    aut = hybrid.Automaton("th", [hybrid.Location("off"), hybrid.Location("on")], [
        hybrid.Edge("off", "on", hybrid.below(lambda t, x, p: x[..., 0], lambda p: p["low"]), name="heat"),
        hybrid.Edge("on", "off", hybrid.above(lambda t, x, p: x[..., 0], lambda p: p["high"]), name="cool")])
    sys = hybrid.System(aut, flow=lambda t, X, P, M, S: np.where(M == 1, 30.0 - X, -X), batched=True)
    traces = hybrid.simulate_batch(sys, np.full((2, 1), 20.0), "off", (0.0, 2.0),
                                   params=[{"low": 18.0, "high": 22.0}, {"low": 19.0, "high": 21.0}],
                                   semantics=hybrid.Sampled(ts=0.01))
    for tr in traces:
        check = hybrid.check_solution(sys, tr)
        assert check.ok, check.message
    tr = traces[0]
    # drop the first jump: its post-jump sample and event; the modes stay "off"
    ev = tr.events[0]
    post = int(np.flatnonzero(tr.j == ev.j)[0])
    keep = np.ones(tr.t.size, dtype=bool)
    keep[post] = False
    bad = altered(tr, t=tr.t[keep], x=tr.x[keep], j=np.where(tr.j[keep] > 0, tr.j[keep] - 1, 0),
                  modes=np.zeros_like(tr.modes[keep]), events=[])
    check = hybrid.check_solution(sys, bad)
    assert not check.ok
    assert any(v.kind == "guard" and v.t == ev.t and "heat" in v.detail for v in check.violations)


def test_result_record_and_refusals():
    th = thermostat()
    tr = hybrid.simulate(th, [20.0], "off", (0.0, 1.0))
    check = hybrid.check_solution(th, tr)
    with pytest.raises(dataclasses.FrozenInstanceError):
        check.ok = False
    doc = check.to_dict()
    assert doc["ok"] is True and doc["n_segments"] == len(doc["segments"])
    assert set(doc["counts"]) == {"residual", "side", "guard", "reset", "zoh"}
    with pytest.raises(hybrid.DeclarationError, match="agents"):
        hybrid.check_solution(thermostat(name="other"), tr)
