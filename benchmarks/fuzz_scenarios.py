"""Generated scenarios in bulk: the property tests' generator, 10 000 runs (issue 11).

``python benchmarks/fuzz_scenarios.py [--n N | --quick] [--seed S] [--domain cheap|full]``
draws ``N`` raw scenarios with :func:`strategies.sample_raw` (tests/strategies.py,
the generator of ``tests/test_generated_scenarios.py``), run ``k`` from its own
``numpy.random.Generator`` seeded by ``SeedSequence(S, spawn_key=(k,))``, so
that any run can be replayed alone. Each one is

1. loaded by :func:`formation_model.scenario.from_dict`, the oracle of
   validity: a :class:`~formation_model.scenario.ScenarioError` counts the
   run as *filtered*, under the first rule it broke (field and rule, with
   indices and numbers elided); any other exception is a failure;
2. simulated by :func:`formation_model.simulation.simulate_scenario` in its
   own semantics with the engine's default work budget
   (``hybrid.Continuous.max_nfev_per_second``, unlike the tests, which lower
   it), under a wall-time watchdog (``--hang-after``, ``signal.setitimer`` as
   in the tests) that reports a hang instead of waiting for ever;
3. checked: the run ends with one of :data:`hybrid.STATUSES` and a message,
   no NaN in the times, states or event times, times rise from 0 to at most
   the duration (to the duration when ``finished``).

A *failure* is a traceback, a hang or a broken check. The script prints the
runs per status and semantics (with the wall time spent in each), the
filtered runs per refusal rule, the slowest runs with what they are, the
total wall time and every failure with its index; it exits 1 when a failure
was found. ``--replay INDEX`` (same ``--seed`` and ``--domain``) prints run
``INDEX``'s scenario as TOML (:func:`strategies.to_toml_text`, loadable by
``formation simulate``), then its outcome as TOML comments.

Domain and cost. ``--domain cheap`` (:data:`strategies.CHEAP`, what the tests
use: at most ~100 samples a run) is the default; ``full``
(:data:`strategies.FULL`, durations up to 2 s, ``t_s`` down to 1 ms) costs
more per run (more samples, and budgets grow with the duration). Neither
makes 10 000 runs fit in ~40 min with the default budget: ``--quick`` (seed
0, cheap) took 3.6 s a run on x86_64, 2 shared cores, nice 10 (so 10 000
runs: ~10 h). Of its 357 s of simulation, 243 s went to the 7 continuous
runs that spent the whole budget (``max_nfev_per_second * (t + 1 s)``
right-hand sides at ~0.3 ms each, ~40 s a run) and ended as
``solver_failed``, 35 s to 3 ``stalled`` ones and 44 s to one finished run
of 1.2e5 evaluations; the median run is ~0.05 s. ``--max-wall S`` stops
starting runs after ``S`` seconds and reports how many ran;
``--nfev-per-second`` lowers the budget (the tests use 5e3) when the point
is coverage rather than the default engine. ``--quick`` is 100 runs: a
check that the script works.

The file is not named ``bench_*.py`` on purpose: ``benchmarks/run.py`` does
not run it by default (``python benchmarks/run.py fuzz_scenarios`` does).
"""

import argparse
import pathlib
import re
import signal
import sys
import time
import traceback
from collections import Counter
from dataclasses import dataclass, replace

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
# The generator lives with the tests (tests/strategies.py) and is not part
# of the package, hence tests/ on the path. It goes last, and the repository
# root first: tests/hybrid, tests/formation_model ... are folders without
# __init__.py, and with only tests/ on sys.path the import system would take
# them for namespace packages before the editable install's finder is asked.
sys.path.insert(0, str(ROOT))
sys.path.append(str(ROOT / "tests"))

import hybrid  # noqa: E402
import strategies  # noqa: E402
from formation_model import scenario  # noqa: E402
from formation_model.scenario import ScenarioError, from_dict  # noqa: E402
from formation_model.simulation import semantics_of, simulate_scenario  # noqa: E402

#: Runs of ``--quick`` and the default ``--n``.
QUICK_RUNS = 100
DEFAULT_RUNS = 10_000
#: Default per-run watchdog [s]: the slowest cheap runs at the default budget
#: take ~50 s on a loaded machine; 300 s is reached by a hang only.
HANG_AFTER_S = 300.0
#: Relative slack of ``t[-1] <= duration`` (round-off of the sample grid),
#: as in tests/test_generated_scenarios.py.
TIME_RTOL = 1e-12
#: Slowest runs listed.
SLOWEST_SHOWN = 5
#: Full tracebacks printed (the table lists every failure).
TRACEBACKS_SHOWN = 20
#: Progress lines on stderr over a run of ``N``.
PROGRESS_LINES = 20
DOMAINS = {"cheap": strategies.CHEAP, "full": strategies.FULL}


# Both derive from BaseException, as KeyboardInterrupt does, so that an
# ``except Exception`` on the way (in the engine, scipy, or run_one's own
# traceback catcher) does not turn them into an ordinary failure.
class RunHung(BaseException):
    """A run went past the watchdog."""


class Stopped(BaseException):
    """SIGTERM: print what was run so far."""


@dataclass
class Outcome:
    """What is kept of one run (the trace is dropped at once)."""

    index: int
    kind: str                  # a status of hybrid.STATUSES, 'filtered' or 'failure'
    semantics: str = ""
    wall_s: float = 0.0        # simulation only (loading excluded) [s]
    detail: str = ""           # refusal key, failure reason, or what the scenario is
    text: str = ""             # full traceback of a failure


def draw(index, seed, domain):
    """Raw scenario ``index`` of the stream ``seed`` (independent of the other indices)."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))
    return strategies.sample_raw(rng, domain)


def refusal_key(exc):
    """``field: rule`` of a refusal, indices and numbers elided, so that equal rules group."""
    fieldname = re.sub(r"\[\d+\]", "[i]", exc.field)
    rule = re.sub(r"-?\d+(\.\d+)?(e[-+]?\d+)?", "#", exc.rule)
    return f"{fieldname}: {rule}"


def trace_problems(tr, duration):
    """Broken checks of one trace (empty when sane)."""
    out = []
    if tr.status not in hybrid.STATUSES:
        out.append(f"status {tr.status!r} is not one of hybrid.STATUSES")
    if not tr.message:
        out.append("no message")
    t = np.asarray(tr.t)
    if np.isnan(np.asarray(tr.x)).any():
        rows = np.flatnonzero(np.isnan(np.asarray(tr.x)).any(axis=1))
        out.append(f"NaN in the state from sample {rows[0]} (t={t[rows[0]]!r})")
    if len(t) == 0 or not np.isfinite(t).all():
        out.append("times empty or not finite")
        return out
    if t[0] != 0.0:
        out.append(f"first time {t[0]!r} != 0")
    if np.any(np.diff(t) < 0):
        out.append(f"times decrease at sample {int(np.flatnonzero(np.diff(t) < 0)[0]) + 1}")
    if t[-1] > duration * (1 + TIME_RTOL):
        out.append(f"last time {t[-1]!r} > duration {duration!r}")
    if tr.status == "finished" and abs(t[-1] - duration) > TIME_RTOL * duration:
        out.append(f"finished at t={t[-1]!r}, not at the duration {duration!r}")
    ev = np.array([e.t for e in tr.events], dtype=float)
    if ev.size and (np.isnan(ev).any() or ev.min() < 0.0 or ev.max() > duration * (1 + TIME_RTOL)):
        out.append("event time NaN or outside [0, duration]")
    return out


def describe(sc, tr):
    """One line saying what a run was."""
    sem = sc.semantics
    step = f"t_s {sc.params['t_s']:.3g} s" if sem == "sampled" else \
        f"rtol {sc.solver['rtol']:.2g}, atol {sc.solver['atol']:.2g}"
    first = tr.message.splitlines()[0] if tr.message else ""
    return (f"{sem}, {sc.n_followers} followers, {len(sc.obstacles)} obstacles, {sc.duration:.3g} s, {step}; "
            f"{tr.status}, nfev {tr.stats.get('nfev', 0)}: {first[:120]}")


def semantics_for(sc, nfev_per_second):
    """The scenario's semantics; the continuous work budget replaced when asked."""
    sem = semantics_of(sc)
    if nfev_per_second is not None and sem.name == "continuous":
        sem = replace(sem, max_nfev_per_second=nfev_per_second)
    return sem


class watchdog:
    """Raise :class:`RunHung` in the main thread after ``seconds`` of wall time."""

    def __init__(self, seconds):
        self.seconds = seconds

    def __enter__(self):
        def fire(signum, frame):
            raise RunHung(f"still running after {self.seconds:g} s of wall time (a hang?)")
        self.previous = signal.signal(signal.SIGALRM, fire)
        signal.setitimer(signal.ITIMER_REAL, self.seconds)

    def __exit__(self, *exc):
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, self.previous)
        return False


def _chained(exc, kind):
    """The exception of class ``kind`` behind ``exc``, if any: raised by a
    signal handler while a numba kernel runs, a :class:`RunHung` or
    :class:`Stopped` comes out as a ``SystemError`` ("returned a result with
    an exception set") whose cause it is."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, kind):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def run_one(index, seed, domain, hang_after, nfev_per_second):
    """Draw, load, simulate and check run ``index``; also return the scenario and trace."""
    raw = draw(index, seed, domain)
    try:
        sc = from_dict(raw)
    except ScenarioError as exc:
        return Outcome(index, "filtered", detail=refusal_key(exc)), raw, None, None
    except Exception as exc:
        return Outcome(index, "failure", detail=f"loader raised {type(exc).__name__}: {exc}",
                       text=traceback.format_exc()), raw, None, None
    start = time.perf_counter()
    try:
        with watchdog(hang_after):
            tr = simulate_scenario(sc, semantics=semantics_for(sc, nfev_per_second))
    except RunHung as exc:
        return Outcome(index, "failure", sc.semantics, time.perf_counter() - start, f"hang: {exc}"), raw, sc, None
    except Exception as exc:
        if _chained(exc, Stopped) is not None:
            raise _chained(exc, Stopped) from None
        hung = _chained(exc, RunHung)
        if hung is not None:
            return Outcome(index, "failure", sc.semantics, time.perf_counter() - start,
                           f"hang: {hung}"), raw, sc, None
        return Outcome(index, "failure", sc.semantics, time.perf_counter() - start,
                       f"simulation raised {type(exc).__name__}: {str(exc)[:200]}",
                       traceback.format_exc()), raw, sc, None
    wall = time.perf_counter() - start
    problems = trace_problems(tr, sc.duration)
    if problems:
        return Outcome(index, "failure", sc.semantics, wall, "; ".join(problems)), raw, sc, tr
    return Outcome(index, tr.status, sc.semantics, wall, describe(sc, tr)), raw, sc, tr


def warm_up():
    """Imports and numba's compiled kernels loaded (or compiled on first use ever)
    before any run is timed: a 0.1 s ``paper`` run in each semantics."""
    for sem in ("sampled", "continuous"):
        simulate_scenario(scenario.load("paper", overrides={"duration": 0.1, "semantics": sem}))


def replay(args, domain):
    """Print run ``args.replay`` as TOML, then its outcome as comments; 1 on a failure."""
    raw = draw(args.replay, args.seed, domain)
    print(strategies.to_toml_text(raw), end="", flush=True)
    warm_up()      # so that the wall time compares with the table's
    out, _, _, tr = run_one(args.replay, args.seed, domain, args.hang_after, args.nfev_per_second)
    print(f"\n# run {args.replay} of seed {args.seed}, domain {args.domain}: {out.kind}"
          + (f" in {out.wall_s:.3f} s" if out.kind != "filtered" else ""))
    # the table's one-line detail, then the run's whole message (the detail cuts it)
    for line in "\n".join((out.detail, tr.message if tr is not None else "", out.text)).strip().splitlines():
        print(f"# {line}")
    return 1 if out.kind == "failure" else 0


def report(outcomes, args, n, wall, warm, stopped):
    """Print the tables of a fuzz run; return the number of failures."""
    budget = args.nfev_per_second or hybrid.Continuous().max_nfev_per_second
    done = len(outcomes)
    print(f"generated scenarios: {done} of {n} runs from index {args.start} (seed {args.seed}, "
          f"domain {args.domain} {DOMAINS[args.domain]}), continuous work budget max_nfev_per_second={budget:g}"
          + (" (engine default)" if args.nfev_per_second is None else ""))
    if stopped:
        print(f"STOPPED after {done} runs ({stopped}): indices {args.start}..{args.start + done - 1} ran")
    runs = [o for o in outcomes if o.kind != "filtered"]
    print(f"\n{'ended as':20s} {'continuous':>10s} {'sampled':>8s} {'total':>7s} {'wall s':>9s} {'max s':>8s}")
    for kind in (*hybrid.STATUSES, "failure"):
        group = [o for o in runs if o.kind == kind]
        count = Counter(o.semantics for o in group)
        spent = sum(o.wall_s for o in group)
        peak = max((o.wall_s for o in group), default=0.0)
        print(f"{kind:20s} {count['continuous']:10d} {count['sampled']:8d} {len(group):7d} "
              f"{spent:9.1f} {peak:8.2f}")
    sem_count = Counter(o.semantics for o in runs)
    print(f"{'simulated':20s} {sem_count['continuous']:10d} {sem_count['sampled']:8d} {len(runs):7d} "
          f"{sum(o.wall_s for o in runs):9.1f}")
    filtered = [o for o in outcomes if o.kind == "filtered"]
    print(f"\nfiltered (refused by the loader): {len(filtered)} of {done}"
          + (f" ({100 * len(filtered) / done:.1f} %)" if done else ""))
    for key, count in Counter(o.detail for o in filtered).most_common():
        print(f"  {count:6d}  {key[:160]}")
    print("\nslowest runs (simulation wall time; replay with "
          f"--replay INDEX --seed {args.seed} --domain {args.domain}):")
    for o in sorted(runs, key=lambda o: o.wall_s, reverse=True)[:SLOWEST_SHOWN]:
        print(f"  {o.wall_s:8.2f} s  index {o.index:6d}  {o.detail[:220]}")
    median = float(np.median([o.wall_s for o in runs])) if runs else 0.0
    print(f"\ntotal wall time: {wall:.1f} s for {done} runs ({wall / max(done, 1):.3f} s a run; median "
          f"simulation {median:.3f} s), after a warm-up of {warm:.1f} s")
    failures = [o for o in outcomes if o.kind == "failure"]
    print(f"failures: {len(failures)}")
    for o in failures:
        print(f"  index {o.index:6d}  {o.semantics or '-':10s}  {o.detail}")
    for o in [o for o in failures if o.text][:TRACEBACKS_SHOWN]:
        print(f"\n-- traceback of index {o.index} --\n{o.text.rstrip()}")
    return len(failures)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=DEFAULT_RUNS, help=f"runs (default {DEFAULT_RUNS})")
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_RUNS} runs: checks the script only")
    ap.add_argument("--seed", type=int, default=0, help="seed of the stream of scenarios (default 0)")
    ap.add_argument("--start", type=int, default=0, metavar="K",
                    help="first index (default 0): runs K .. K+N-1, so a long stream can be split "
                         "into parts (each index draws independently of the others)")
    ap.add_argument("--domain", choices=sorted(DOMAINS), default="cheap",
                    help="strategies.CHEAP (default, the tests' domain) or strategies.FULL")
    ap.add_argument("--hang-after", type=float, default=HANG_AFTER_S, metavar="S",
                    help=f"per-run watchdog: wall seconds after which a run counts as hung (default {HANG_AFTER_S:g})")
    ap.add_argument("--max-wall", type=float, default=None, metavar="S",
                    help="start no run after S seconds of wall time (report how many ran)")
    ap.add_argument("--nfev-per-second", type=float, default=None, metavar="F",
                    help="continuous work budget instead of the engine's default")
    ap.add_argument("--replay", type=int, default=None, metavar="INDEX",
                    help="print run INDEX as TOML and its outcome, nothing else")
    # under benchmarks/run.py the command line holds benchmark names: ignored
    args, _ = ap.parse_known_args(argv)
    domain = DOMAINS[args.domain]
    if args.replay is not None:
        return replay(args, domain)
    n = QUICK_RUNS if args.quick else args.n

    def stop(signum, frame):
        raise Stopped(signal.Signals(signum).name)

    start = time.perf_counter()
    warm_up()
    warm = time.perf_counter() - start
    signal.signal(signal.SIGTERM, stop)
    start = time.perf_counter()
    outcomes, stopped = [], ""
    every = max(1, n // PROGRESS_LINES)
    try:
        for k in range(args.start, args.start + n):
            if args.max_wall is not None and time.perf_counter() - start > args.max_wall:
                stopped = f"--max-wall {args.max_wall:g} s reached"
                break
            outcomes.append(run_one(k, args.seed, domain, args.hang_after, args.nfev_per_second)[0])
            if len(outcomes) % every == 0:
                bad = sum(o.kind == "failure" for o in outcomes)
                print(f"[{len(outcomes)}/{n} runs, {time.perf_counter() - start:.0f} s, {bad} failures]",
                      file=sys.stderr, flush=True)
    except (Stopped, KeyboardInterrupt) as exc:
        stopped = f"{type(exc).__name__} {exc}".strip()
    return 1 if report(outcomes, args, n, time.perf_counter() - start, warm, stopped) else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
