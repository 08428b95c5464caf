"""The model over a batch: each run of a batch gives the bits of the same run alone."""

import types

import numpy as np
import pytest

from formation_model import scenario, simulate_batch, simulate_scenario
from formation_model.leader import LeaderPath
from formation_model.model import AVOIDANCE, FOLLOWING, RENDEZVOUS, FormationModel

SURFACES = ("z1", "clearance", "s_eps_f", "s_C_alpha", "s_eps_rdv", "s_gate_rdv", "s_gamma", "s_gate_ca")

#: Eight different runs of the paper scenario: seeds, a gain, every variant
#: that can share a batch, another leader path and other obstacles.
OVERRIDES = [
    {},
    {"seed": 1},
    {"seed": 2, "K_f": 3.0},
    {"seed": 3, "denominator": "corrected", "rendezvous_omega": "corrected"},
    {"seed": 4, "eta_v": "zero", "avoidance_exit": "literal"},
    {"seed": 5, "chi": 0.05, "meeting_band": 0.1},
    {"seed": 6, "rand_hold": 0.2, "K_rdv": 2.0},
    {"seed": 7, "denominator": "corrected"},
]


def paper_records(overrides=OVERRIDES, jitter=0.1, seed=11):
    """Run records of ``paper`` with the overrides and initial poses jittered by +-``jitter`` m."""
    rng = np.random.default_rng(seed)
    records = []
    for k, ov in enumerate(overrides):
        rec = scenario.load("paper", overrides=ov).record()
        robots = np.asarray(rec["robots"])
        robots[:, :2] += rng.uniform(-jitter, jitter, size=(len(robots), 2))
        rec["robots"] = robots.tolist()
        if k == 5:
            rec["leader"] = {"start": [0.0, 0.5, 0.1], "segments": [[30.0, 0.25, 0.05], [30.0, 0.3, 0.0]]}
        if k == 6:
            rec["obstacles"] = (np.asarray(rec["obstacles"]) + 0.3).tolist()
        records.append(rec)
    return records


def _states(model, rng, k):
    """States of every run, followers gathered around an obstacle so that the meeting points are used."""
    x = model.initial_state() + rng.normal(scale=0.5, size=(model.B, model.n_state))
    n = model.n
    obst = np.asarray(model.records[0]["obstacles"])[k % 2]
    x[:, :n] = obst[0] + rng.normal(scale=0.4, size=(model.B, n))
    x[:, n:2 * n] = obst[1] + rng.normal(scale=0.4, size=(model.B, n))
    return x


def test_every_callback_of_a_batch_equals_the_runs_alone():
    records = paper_records()
    batch = FormationModel(records)
    alone = [FormationModel(r) for r in records]
    rng = np.random.default_rng(5)
    n, B = batch.n, batch.B
    participants = 0
    for k in range(10):
        X = _states(batch, rng, k)
        modes = rng.choice([FOLLOWING, RENDEZVOUS, AVOIDANCE], size=(B, n))
        sigma = rng.choice([-1.0, 0.0, 0.5, 1.0], size=(B, n, 2))
        U = rng.normal(size=(B, 4, n))
        t = 0.37 * k
        got = {f: getattr(batch, f)(t, X, records) for f in SURFACES}
        got["control"] = batch.control(t, X, records, modes, sigma)
        got["plant"] = batch.plant(t, X, records, modes, U)
        for b, m in enumerate(alone):
            x = X[b].copy()
            for f in SURFACES:
                assert got[f][b].tobytes() == getattr(m, f)(t, x, records[b]).tobytes(), (f, b)
            assert got["control"][b].tobytes() == m.control(t, x, records[b], modes[b], sigma[b]).tobytes()
            assert got["plant"][b].tobytes() == m.plant(t, x, records[b], modes[b], U[b]).tobytes()
            participants += int(np.isfinite(m._avoid(t, x)[1]).sum())
    # the avoidance geometry was exercised, not only its placeholders
    assert participants > 30


def test_compacted_rows_use_the_parameters_of_the_runs_left():
    records = paper_records()
    batch = FormationModel(records)
    rng = np.random.default_rng(8)
    X = _states(batch, rng, 0)
    rows = np.array([1, 4, 6])
    # what hybrid.BatchParams offers the model: the positions of the active runs
    p = types.SimpleNamespace(index=rows)
    modes = np.full((len(rows), batch.n), RENDEZVOUS)
    sigma = np.ones((len(rows), batch.n, 2))
    u = batch.control(1.0, X[rows], p, modes, sigma)
    for k, b in enumerate(rows):
        m = FormationModel(records[b])
        assert u[k].tobytes() == m.control(1.0, X[b].copy(), records[b], modes[k], sigma[k]).tobytes()
    assert np.array_equal(batch.level("delta")(p), np.asarray([records[b]["delta"] for b in rows]))


def test_runs_of_different_shapes_or_laws_cannot_share_a_batch():
    rec = scenario.load("paper").record()
    fewer = dict(rec, robots=rec["robots"][:2])
    with pytest.raises(ValueError, match=r"records\[1\]\.robots"):
        FormationModel([rec, fewer])
    eq16 = scenario.load("paper", overrides={"rendezvous_omega": "eq16"}).record()
    with pytest.raises(ValueError, match="rendezvous_omega"):
        FormationModel([rec, eq16])
    with pytest.raises(ValueError, match="empty batch"):
        FormationModel([])


def paper_scenarios(duration=11.0):
    """The runs of :func:`paper_records` as scenarios (11 s: the first avoidance starts at 10.6 s)."""
    out = []
    for ov, rec in zip(OVERRIDES, paper_records()):
        sc = scenario.load("paper", overrides=dict(ov, duration=duration))
        sc.robots = np.asarray(rec["robots"])
        sc.leader = LeaderPath.from_dict(rec["leader"])
        sc.obstacles = np.asarray(rec["obstacles"])
        out.append(sc)
    return out


@pytest.mark.parametrize("chunk_size", [3, 7])
def test_each_trace_of_a_batch_equals_the_run_alone(chunk_size):
    scs = paper_scenarios()
    # chunks of 3: 3 + 3 + 2 runs; of 7: 7 + 1 (a chunk of one takes the
    # single-record model)
    traces = simulate_batch(scs, reduce=lambda tr, sc: (tr, sc), chunk_size=chunk_size)
    switches = 0
    for (tr, sc_seen), sc in zip(traces, scs):
        assert sc_seen is sc
        alone = simulate_scenario(sc, semantics="sampled")
        for key in ("t", "j", "x", "modes"):
            assert np.asarray(getattr(tr, key)).tobytes() == np.asarray(getattr(alone, key)).tobytes(), key
        assert tr.events == alone.events and tr.sliding == alone.sliding
        assert (tr.status, tr.message) == (alone.status, alone.message)
        assert tr.params == alone.params
        switches += len(tr.events)
    # the runs differ from each other, and they switch (avoidance included)
    assert len({np.asarray(tr.x).tobytes() for tr, _ in traces}) == len(scs)
    assert switches > 8 and any(e.target == "avoidance" for tr, _ in traces for e in tr.events)


def test_simulate_batch_refuses_mixed_shapes_before_work():
    a = scenario.load("paper", overrides={"duration": 1.0})
    b = scenario.load("paper", overrides={"duration": 2.0})
    with pytest.raises(ValueError, match=r"scenarios\[1\]\.duration"):
        simulate_batch([a, b])
    c = scenario.load("paper", overrides={"duration": 1.0, "rendezvous_omega": "eq16"})
    with pytest.raises(ValueError, match="rendezvous_omega"):
        simulate_batch([a, c])


def test_a_run_that_ends_early_stops_alone_and_the_others_keep_their_bits():
    # lambda = 0.9 > Lambda = 0.7: the avoidance edges loop at one instant as
    # soon as a clearance falls in [0.7, 0.9] (8.57 s); the engine then
    # compacts that run out and the model serves the remaining rows
    scs = [scenario.load("paper", overrides=dict(ov, duration=9.0))
           for ov in ({"seed": 1}, {"lambda": 0.9}, {"seed": 2, "K_f": 4.0})]
    traces = simulate_batch(scs)
    assert traces[1].status == "instantaneous_loop" and traces[1].t[-1] < 9.0
    for tr, sc in zip(traces, scs):
        alone = simulate_scenario(sc, semantics="sampled")
        assert (tr.status, tr.message) == (alone.status, alone.message)
        for key in ("t", "j", "x", "modes"):
            assert np.asarray(getattr(tr, key)).tobytes() == np.asarray(getattr(alone, key)).tobytes(), key
        assert tr.events == alone.events
    assert traces[0].status == traces[2].status == "finished" and traces[0].t[-1] == 9.0
