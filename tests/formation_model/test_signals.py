"""signals() over all samples at once equals the model evaluated sample by sample."""

import types

import numpy as np

from formation_model import scenario, signals, summary
from formation_model.model import FormationModel


def _trace_near_obstacles(rec, n_samples, seed):
    """A trace-like record of states scattered around the obstacles, so that
    followers take part in meeting points at many samples."""
    rng = np.random.default_rng(seed)
    m = FormationModel(rec)
    n = m.n
    t = np.arange(n_samples) * 0.1
    x = m.initial_state() + rng.normal(scale=0.3, size=(n_samples, 9 * n))
    centre = m.obstacles[rng.integers(0, len(m.obstacles), size=n_samples)]
    x[:, :n] = centre[:, :1] + rng.normal(scale=0.5, size=(n_samples, n))
    x[:, n:2 * n] = centre[:, 1:] + rng.normal(scale=0.5, size=(n_samples, n))
    modes = rng.integers(0, 3, size=(n_samples, n))
    return types.SimpleNamespace(params=rec, t=t, x=x, modes=modes)


def test_avoidance_signals_equal_the_per_sample_model():
    for overrides in ({}, {"meeting_band": 0.0, "avoidance_exit": "literal"}):
        rec = scenario.load("paper", overrides=overrides).record()
        tr = _trace_near_obstacles(rec, 300, seed=4)
        sig = signals(tr)
        model = FormationModel(rec)
        for s in range(len(tr.t)):
            clear = model.clearance(tr.t[s], tr.x[s], rec)
            gamma, d_c = (a[0] for a in model._avoid(tr.t[s], tr.x[s]))   # one run: row 0
            assert sig["clearance"][s].tobytes() == clear.tobytes()
            # where nobody takes part the signals say so (d_c = inf, gamma
            # NaN); the model's callbacks hold the continuous extension there
            inside = clear <= model.r_exit
            assert sig["d_c"][s][inside].tobytes() == d_c[inside].tobytes()
            assert sig["gamma"][s][inside].tobytes() == gamma[inside].tobytes()
            assert np.all(np.isinf(sig["d_c"][s][~inside])) and np.all(np.isnan(sig["gamma"][s][~inside]))
            assert np.all(np.isfinite(d_c))
        # most samples have somebody within r_exit: the meeting points were used
        assert np.isfinite(sig["d_c"]).mean() > 0.5


def test_clearance_signal_by_hand():
    # one follower 0.3 m east of obstacle 0, the others far away: its
    # clearance is 0.3 m and the meeting point is the mean of the two
    # positions (band 0: weight 1 inside Lambda), 0.15 m to its west
    rec = scenario.load("paper", overrides={"meeting_band": 0.0}).record()
    m = FormationModel(rec)
    x = m.initial_state()
    ox, oy = m.obstacles[0]
    x[[0, 1, 2]] = ox + 0.3, -20.0, 20.0
    x[[3, 4, 5]] = oy, -20.0, 20.0
    x[6] = 0.0                               # heading east, away from the meeting point
    tr = types.SimpleNamespace(params=rec, t=np.array([0.0]), x=x[None], modes=np.zeros((1, 3), int))
    sig = signals(tr)
    assert abs(sig["clearance"][0, 0] - 0.3) < 1e-12
    assert abs(sig["d_c"][0, 0] - 0.15) < 1e-12
    assert abs(sig["gamma"][0, 0]) < 1e-12   # theta_i - (gamma_bar + pi) = 0 - (pi + pi) wrapped
    assert np.isinf(sig["d_c"][0, 1:]).all()


def test_summary_carries_the_scenario_warnings():
    rec = scenario.load("paper").record()
    rec["warnings"] = ["something the scenario noticed"]
    tr = _trace_near_obstacles(rec, 5, seed=1)
    tr.events, tr.agents, tr.status, tr.message = [], ["follower[0]", "follower[1]", "follower[2]"], "finished", ""
    tr.semantics, tr.sliding, tr.stats = {"name": "sampled"}, [], {"nfev": 0, "wall_time_s": 0.0}
    assert summary(tr)["warnings"] == ["something the scenario noticed"]
    del rec["warnings"]
    assert summary(tr)["warnings"] == []
