"""Bouncing ball: impact times and accumulation time in closed form."""

import math

import numpy as np
import pytest

import hybrid
from hybrid_systems import rel_err


def impact_times(h, g, e, n):
    """t_1 = sqrt(2h/g); each flight after impact k lasts 2 e^k sqrt(2 g h) / g."""
    t = [math.sqrt(2 * h / g)]
    v = math.sqrt(2 * g * h)
    for k in range(1, n):
        t.append(t[-1] + 2 * (e ** k) * v / g)
    return np.array(t)


@pytest.mark.parametrize("h,e", [(1.0, 0.8), (2.5, 0.5), (0.3, 0.9)])
def test_impacts_and_accumulation(ball, h, e):
    g = 9.81
    tr = hybrid.simulate(ball, [h, 0.0], "fly", (0.0, 30.0), params={"g": g, "e": e})
    assert tr.status == "zeno"
    times = np.array([ev.t for ev in tr.events])
    expected = impact_times(h, g, e, 8)
    assert rel_err(times[:8], expected) < 1.0          # 1e-8 relative
    t_z = math.sqrt(2 * h / g) * (1 + 2 * e / (1 - e))
    assert tr.zeno.accumulation_time == pytest.approx(t_z, rel=1e-6)
    assert tr.zeno_detected["edges"] == ["bounce"]
    assert tr.t[-1] < t_z
    # no event twice at one instant: the reset leaves x = 0, which must not refire
    assert np.all(np.diff(times) > 0)
    assert tr.events[0].edge == "bounce" and tr.events[0].predicate != "initial"
    assert np.all(np.isfinite(tr.x))


def test_readme_example(ball):
    tr = hybrid.simulate(ball, x0=[1.0, 0.0], mode0="fly", t_span=(0.0, 10.0),
                         params={"g": 9.81, "e": 0.8})
    assert tr.status == "zeno"
    assert tr.zeno.accumulation_time == pytest.approx(4.0637, abs=1e-4)
    assert tr.events[0].t == pytest.approx(math.sqrt(2 / 9.81), rel=1e-9)
    verdict = tr.zeno.agents["ball"]
    assert verdict.verdict == "zeno" and verdict.per_edge == {"bounce": len(tr.events)}


def test_jump_stores_both_samples(ball):
    tr = hybrid.simulate(ball, [1.0, 0.0], "fly", (0.0, 0.6), params={"g": 9.81, "e": 0.8})
    k = np.flatnonzero(np.diff(tr.j))[0]
    assert tr.t[k] == tr.t[k + 1]
    assert tr.x[k, 1] == pytest.approx(-math.sqrt(2 * 9.81), rel=1e-9)
    assert tr.x[k + 1, 1] == pytest.approx(0.8 * math.sqrt(2 * 9.81), rel=1e-9)
