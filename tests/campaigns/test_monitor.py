"""A chunk's rows reduced together (campaigns.monitor) equal the trace-by-trace reduction, value for value.

The reference is :func:`campaigns.jobs.reduce_trace`: ``formation_model.signals``
of one trace and the registry on it, with the derived quantities computed
for that trace. The runs vary what the chunk shares or not (poses, headings,
``lambda`` and ``Lambda``, ``K_f``, which moves ``Delta_i`` and ``T_f_bar``,
``meeting_band``, the disturbance seed), and 30 of them follow another
leader path, so that a value taken from the wrong run cannot pass.
"""

import math

import pytest

from campaigns import monitor
from campaigns.ensemble import ensemble_spec
from campaigns.jobs import reduce_trace, run_chunk, scenario_of_run
from formation_model import scenario, simulate_batch

#: Long enough for every follower to visit the three modes of the supervisor.
DURATION = 25.0
PERTURB = ("seed", "poses=0.3", "headings=0.4", "lambda=0.45:0.55", "Lambda=0.65:0.8", "meeting_band=0.03:0.08",
           "K_f=4:6")


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def _spec(leader_start=None, seed=0):
    base = scenario.load("paper", overrides={"duration": DURATION, "semantics": "sampled"})
    if leader_start is not None:
        raw = scenario.to_raw(base)
        raw["leader"]["start"] = leader_start
        base = scenario.from_dict(raw)
    return ensemble_spec(base, semantics="sampled", perturb=PERTURB, seed=seed)


@pytest.fixture(scope="module")
def traces():
    # 100 runs: 70 behind the paper's leader, 30 behind a leader starting elsewhere
    runs = [scenario_of_run(_spec(), k).scenario for k in range(70)]
    shifted = _spec([0.6, -0.4, 0.1], seed=1)
    runs += [scenario_of_run(shifted, k).scenario for k in range(30)]
    return simulate_batch(runs[:70], chunk_size=70) + simulate_batch(runs[70:], chunk_size=30)


def test_chunk_rows_equal_trace_rows_on_100_runs(traces):
    assert len(traces) == 100
    expected = [reduce_trace(tr) for tr in traces]
    # one stacked reduction over all 100 runs and both leader paths
    got = monitor.reduce_chunk(traces, _spec().schema)
    assert len(got) == 100
    for k, (want, row) in enumerate(zip(expected, got)):
        assert row.keys() == want.keys(), k
        bad = {key: (want[key], row[key]) for key in want if not _same(want[key], row[key])}
        assert not bad, (k, bad)
    # the runs differ: a reduction that mixed them up would not match
    assert len({row["min_separation"] for row in expected}) > 50
    # every mode was visited by some run, so every kind of bound was evaluated
    applied = {key for row in expected for key, v in row.items() if key.endswith("_applied") and v}
    assert any(key.startswith("eq20_gamma_envelope") for key in applied)
    assert any(key.startswith("eq15_eps_rdv_envelope") for key in applied)
    assert any(key.startswith("eq11_eps_f_envelope") for key in applied)


def test_run_chunk_rows_are_reduce_trace_rows():
    # The campaign path: run_chunk reduces a sampled chunk with the monitor; its rows are those of
    # each run simulated alone and reduced by reduce_trace (the solution check on, at rate 1).
    base = scenario.load("paper", overrides={"duration": 4.0, "semantics": "sampled"})
    spec = ensemble_spec(base, semantics="sampled", perturb=("seed", "poses=0.2"), seed=5, check_rate=1.0)
    rows = run_chunk(spec, 3, 7)
    assert [r["run"] for r in rows] == [3, 4, 5, 6]
    from campaigns.jobs import check_row

    for row in rows:
        trace = simulate_batch([scenario_of_run(spec, row["run"]).scenario])[0]
        want = {**reduce_trace(trace), **check_row(trace)}
        assert sorted(row) == sorted(spec.schema.columns), set(row) ^ set(spec.schema.columns)
        bad = {key: (want[key], row[key]) for key in want if not _same(want[key], row[key])}
        assert not bad, (row["run"], bad)
