"""Property tests over generated scenarios (issue 11, "Generated scenarios").

Scenarios come from :mod:`strategies` (tests/strategies.py): the whole valid
domain of the loader, which is also the oracle of validity. For each
generated scenario:

- the loader's TOML path and :func:`formation_model.scenario.to_toml` give
  back the same run record;
- the run ends with one of :data:`hybrid.STATUSES`, within a wall-time
  deadline that only a hang can reach, its trace holds no NaN, its times
  rise from 0 to at most the duration (to the duration when ``finished``),
  and it starts where the scenario puts the robots;
- ``formation simulate`` exits 0 exactly when the run finished (else 1),
  writes a ``summary.json`` that is strict JSON and names that status, and
  ``formation zeno`` on the folder exits 0 or 1; ``formation check`` exits 0
  or 1 and ``--json`` is strict JSON;
- a corrupted scenario (bad type, NaN/inf, negative distance, unknown key ...)
  is refused by the loader naming the field, and by ``check`` and
  ``simulate`` with exit 2, one line on stderr and no output folder.

Cost (CI): examples are derandomized (the same examples on every run, no
example database) and :data:`strategies.CHEAP` keeps runs at most ~100
samples. Continuous runs get the engine's own work budget
(``max_nfev_per_second``) lowered to :data:`TEST_NFEV_PER_SECOND`: the
default 1e5 lets a stiff 20-follower run take ~1 min, which
``benchmarks/fuzz_scenarios.py`` (default budget, 10 000 runs) covers.
``formation check`` costs ~5 s a call (differential evolution over the
feasibility problem), hence its few examples.
"""

import json
import math
import signal
from contextlib import contextmanager
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hybrid
import strategies as gen
from formation.cli import main
from formation.commands import simulate as simulate_command
from formation_model.scenario import ScenarioError, from_dict, load, to_toml
from formation_model.simulation import semantics_of, signals, simulate_scenario

#: Work budget of continuous runs in these tests [RHS evaluations per simulated
#: second]: a tenth of the engine's default, still ~10 times what the paper run
#: needs (about 1000/s, hybrid.semantics.Continuous), so ordinary runs finish
#: and stiff ones end as 'solver_failed' after ~1.5e4 evaluations.
TEST_NFEV_PER_SECOND = 5e3
#: Wall time after which one example counts as hung [s]. Measured worst case
#: under the lowered budget: a few seconds on a loaded machine; with the
#: default budget ~50 s (benchmarks/fuzz_scenarios.py). Not a speed claim.
HANG_DEADLINE_S = 120.0

COMMON = dict(derandomize=True, database=None, deadline=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


class ExampleHung(Exception):
    """An example ran past :data:`HANG_DEADLINE_S`."""


@contextmanager
def hang_deadline(seconds=HANG_DEADLINE_S):
    """Raise :class:`ExampleHung` in the main thread after ``seconds`` of wall time."""
    def fire(signum, frame):
        raise ExampleHung(f"example still running after {seconds:g} s of wall time (a hang)")
    previous = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def budgeted(sc):
    """The scenario's own semantics, with the continuous work budget of the tests."""
    sem = semantics_of(sc)
    return replace(sem, max_nfev_per_second=TEST_NFEV_PER_SECOND) if sem.name == "continuous" else sem


def strict_json(text):
    """``json.loads`` refusing NaN/Infinity (the project's policy: non-finite -> null)."""
    def refuse(name):
        raise ValueError(f"non-JSON constant {name}")
    return json.loads(text, parse_constant=refuse)


def assert_trace_sane(tr, sc):
    """Status named, no NaN, times in [0, duration], initial poses as given."""
    assert tr.status in hybrid.STATUSES, tr.status
    assert tr.message, "a run must say why it ended"
    assert not np.isnan(tr.x).any(), f"NaN in the state ({tr.status}: {tr.message})"
    assert np.isfinite(tr.t).all()
    assert tr.t[0] == 0.0 and np.all(np.diff(tr.t) >= 0)
    assert tr.t[-1] <= sc.duration * (1 + 1e-12)
    if tr.status == "finished":
        assert tr.t[-1] == pytest.approx(sc.duration, rel=1e-12, abs=0)
    sig = signals(tr)
    # the first sample is the scenario's placement (column 0 is the leader)
    np.testing.assert_array_equal(sig["x"][0, 1:], sc.robots[:, 0])
    np.testing.assert_array_equal(sig["y"][0, 1:], sc.robots[:, 1])
    assert np.isfinite(sig["x"]).all() and np.isfinite(sig["y"]).all()


# -- valid domain ---------------------------------------------------------------------------


@settings(max_examples=120, **COMMON)
@given(gen.scenarios(gen.FULL))
def test_generated_scenario_loads_from_toml_and_round_trips(tmp_path_factory, pair):
    raw, sc = pair
    folder = tmp_path_factory.mktemp("toml")
    path = folder / "generated.toml"
    path.write_text(gen.to_toml_text(raw), encoding="utf-8")
    from_file = load(path)
    assert from_file.record() == sc.record()
    # to_toml promises load(dump(sc)).record() == sc.record() (floats by repr)
    again = folder / "again.toml"
    again.write_text(to_toml(sc), encoding="utf-8")
    assert load(again).record() == sc.record()


@settings(max_examples=60, **COMMON)
@given(gen.scenarios(gen.CHEAP))
def test_generated_run_ends_with_a_named_status_and_no_nan(pair):
    _, sc = pair
    with hang_deadline():
        tr = simulate_scenario(sc, semantics=budgeted(sc))
    assert_trace_sane(tr, sc)


@settings(max_examples=30, **COMMON)
@given(gen.scenarios(gen.CHEAP))
def test_generated_simulate_and_zeno_commands_exit_0_or_1(tmp_path_factory, monkeypatch, capsys, pair):
    raw, sc = pair
    folder = tmp_path_factory.mktemp("cli")
    path = folder / "generated.toml"
    path.write_text(gen.to_toml_text(raw), encoding="utf-8")
    # the command's simulation with the tests' work budget (see module docstring)
    monkeypatch.setattr(simulate_command, "simulate_scenario",
                        lambda s, progress=False: simulate_scenario(s, semantics=budgeted(s), progress=progress))
    out = folder / "run"
    with hang_deadline():
        code = main(["simulate", str(path), "--out", str(out), "--no-progress"])
        captured = capsys.readouterr()
        assert code in (0, 1), captured.err
        doc = strict_json((out / "summary.json").read_text(encoding="utf-8"))
        assert doc["status"] in hybrid.STATUSES
        assert code == (0 if doc["status"] == "finished" else 1)
        code = main(["zeno", str(out), "--json"])
        captured = capsys.readouterr()
        assert code in (0, 1), captured.err
        assert strict_json(captured.out)["run_status"] == doc["status"]


@settings(max_examples=1, **COMMON)
@given(gen.scenarios(gen.FULL))
def test_generated_check_exits_0_or_1_with_strict_json(tmp_path_factory, capsys, pair):
    raw, _ = pair
    path = tmp_path_factory.mktemp("check") / "generated.toml"
    path.write_text(gen.to_toml_text(raw), encoding="utf-8")
    with hang_deadline():
        code = main(["check", str(path), "--json"])
    captured = capsys.readouterr()
    assert code in (0, 1), captured.err
    strict_json(captured.out)


# -- invalid inputs -------------------------------------------------------------------------


@st.composite
def corrupted(draw):
    """A valid raw scenario and one corruption of it."""
    raw = draw(gen.raw_scenarios(gen.CHEAP))
    return raw, draw(st.sampled_from(gen.corruptions(raw)))


@settings(max_examples=100, **COMMON)
@given(corrupted())
def test_corrupted_scenario_is_refused_with_exit_2_and_one_line(tmp_path_factory, capsys, case):
    raw, bad = case
    with pytest.raises(ScenarioError) as info:
        from_dict(bad.apply(raw))
    assert info.value.field.startswith(bad.field), (bad.name, str(info.value))
    folder = tmp_path_factory.mktemp("bad")
    path = folder / "bad.toml"
    path.write_text(gen.to_toml_text(bad.apply(raw)), encoding="utf-8")
    out = folder / "run"
    for argv in (["check", str(path)], ["simulate", str(path), "--out", str(out)]):
        code = main(argv)
        captured = capsys.readouterr()
        assert code == 2, (bad.name, argv[0], captured.err)
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"formation {argv[0]}: error: "), captured.err
        assert bad.field in lines[0]
    assert not out.exists()


@pytest.mark.xfail(strict=True, reason="issue 11 (owner D1): robots.random reads params.Lambda before it is "
                   "validated: NaN names robots.random, a string gives a TypeError/ValueError traceback")
@pytest.mark.parametrize("Lambda", [float("nan"), "far", ["far", "far", "far"]])
def test_random_placement_validates_Lambda_first(Lambda):
    """Found by the generated corruptions: ``Lambda`` must be refused as
    ``params.Lambda`` (a number, finite) whatever the placement."""
    raw = {"base": "paper", "robots": {"random": 3}, "params": {"Lambda": Lambda}}
    with pytest.raises(ScenarioError) as info:
        from_dict(raw)
    assert info.value.field.startswith("params.Lambda")


#: ``--set`` values that break a stated rule, whatever the rest of the scenario.
BAD_SETS = {
    "lambda": ("-0.5", "nan", "inf", "'far'", "0"),
    "delta": ("-1.0", "-inf"),
    "t_s": ("0.0", "-0.01", "nan"),
    "d_min": ("-1.0", "-2", "nan"),
    "duration": ("-1", "0", "inf", "nan"),
    "v_max": ("0", "true", "[1, 2]"),
    "solver.rtol": ("10", "0", "nan"),
    "denominator": ("both",),
    "obstacles": ("[[1, 2, 3]]", "[[nan, 0]]"),
}


@settings(max_examples=40, **COMMON)
@given(st.sampled_from([(name, value) for name, values in BAD_SETS.items() for value in values]))
def test_bad_set_value_is_refused_with_exit_2_and_one_line(tmp_path_factory, capsys, item):
    name, value = item
    out = tmp_path_factory.mktemp("set") / "run"
    for argv in (["check", "paper", "--set", f"{name}={value}"],
                 ["simulate", "paper", "--set", f"{name}={value}", "--out", str(out)]):
        code = main(argv)
        captured = capsys.readouterr()
        assert code == 2, (argv, captured.err)
        lines = captured.err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"formation {argv[0]}: error: "), captured.err
        assert name.split(".")[-1] in lines[0], lines[0]
    assert not out.exists()


def test_strategy_reaches_the_edges_of_the_domain():
    """The generator draws what the issue lists (counted over 400 numpy draws
    of the same generator): a strategy that never reached them would pass
    every property above vacuously."""
    rng = np.random.default_rng(11)
    seen = {"n=1": False, "n>=15": False, "near threshold": False, "sampled": False, "continuous": False,
            "d_min<-0.999": False, "d_max>10": False, "K_f<0.01": False, "K_f>100": False,
            "robot near obstacle": False, "points": False, "random placement": False}
    readings = {key: set() for key in gen.VARIANTS}
    for _ in range(400):
        raw = gen.sample_raw(rng)
        try:
            sc = from_dict(raw)
        except ScenarioError:
            continue
        n, p = sc.n_followers, sc.params
        seen["n=1"] |= n == 1
        seen["n>=15"] |= n >= 15
        seen[sc.semantics] = True
        seen["d_min<-0.999"] |= p["d_min"] < -0.999
        seen["d_max>10"] |= p["d_max"] > 10
        seen["K_f<0.01"] |= p["K_f"] < 0.01
        seen["K_f>100"] |= p["K_f"] > 100
        seen["points"] |= sc.disturbance_points is not None
        seen["random placement"] |= isinstance(raw["robots"], dict)
        pts = np.vstack((sc.leader.start[:2], sc.robots[:, :2]))
        d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))[np.triu_indices(len(pts), 1)]
        # within 1 % above the refusal threshold 1e-3 lambda
        seen["near threshold"] |= bool(len(d) and d.min() < 1.01e-3 * max(p["lambda"]))
        if len(sc.obstacles):
            do = np.hypot(*(sc.robots[:, None, :2] - sc.obstacles[None]).transpose(2, 0, 1))
            seen["robot near obstacle"] |= bool(do.min() < min(p["lambda"]))
        for key, value in sc.variants.items():
            readings[key].add(value)
    assert all(seen.values()), [k for k, v in seen.items() if not v]
    assert readings == {key: set(values) for key, values in gen.VARIANTS.items()}
    assert math.isclose(gen.NEAR_EXP_MAX, 3.0)
