"""Falsification: search a declared uncertainty for runs that break a requirement.

A falsification problem (:class:`FalsifySpec`) is a base scenario, a search
space (:mod:`campaigns.space`: ``poses=M``, ``headings=A``, ``NAME=LO:HI``,
``disturbance=K``), an objective (:class:`Objective`: the robustness of a
bound of :mod:`reports.registry`, or of an STL formula, :mod:`campaigns.stl`),
an optimizer (:mod:`campaigns.optimizers`), a budget of simulations per trial
and a number of trials. Trial ``t`` draws all its randomness from
``numpy.random.SeedSequence(seed).spawn(trials)[t]``, so its history does not
depend on the number of workers nor on the order in which trials finish.
Trials are the jobs, run by the campaigns' one job runner
(:class:`campaigns.execute.JobRunner`: in-process or one Dask task per
trial): each finished trial is stored (:class:`campaigns.store.Store`, one
file per trial), and the same call resumes after an interruption.

The statistics are those of ARCH-COMP's falsification category: the
falsification rate over the trials and the mean and median number of
simulations of the falsified trials (a trial's count includes its
falsifying simulation).

Every simulation goes through :func:`simulate_runs`: sampled-data runs in one
batched simulation (:func:`formation_model.simulate_batch`, each trace
bit-identical to the run alone), continuous-time runs one at a time.

References
----------
ARCH-COMP 2023 Category Report: Falsification (G. Ernst et al.); Y.
Annpureddy et al., "S-TaLiRo", TACAS 2011; Guerra et al. 2015 for the bounds.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from formation_model import scenario as scenario_mod
from formation_model import simulate_batch, simulate_scenario
from formation_model.scenario import ScenarioError
from hybrid import jsonio

from .execute import JobRunner
from .optimizers import OPTIMIZERS, search
from .space import parse_space
from .stl import compile_requirement, robustness_of_trace
from .store import KeyedSpec

__all__ = ["FalsifyError", "Objective", "parse_objective", "FalsifySpec", "Problem", "TrialResult",
           "simulate_runs", "run_trial", "run_falsification", "FalsificationResult", "summarize",
           "history_csv", "validation_csv", "falsifying_scenario", "robustness_figure", "report_markdown",
           "trial_seeds", "SPEC_VERSION"]

#: Version of the spec layout (part of the store key).
SPEC_VERSION = 1


class FalsifyError(ScenarioError):
    """An invalid falsification request (field, value, rule; exit status 2)."""


# -- objective ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Objective:
    """What a run is scored by: its robustness (negative = requirement violated).

    Attributes
    ----------
    kind : {'bound', 'spec'}
    text : str
        ``ID[:FOLLOWER]`` or the formula, as given.
    bound_id : str or None
    follower : int or None
        0-based; ``None``: the minimum over all followers.
    requirement : campaigns.stl.Requirement or None
    """

    kind: str
    text: str
    bound_id: str | None = None
    follower: int | None = None
    requirement: object = None

    def robustness(self, trace):
        """Robustness of a run [unit of the bound or formula].

        A bound takes the registry's robustness (its signed margin; ``+inf``
        where it never applied: a run where it does not apply cannot break
        it); several followers take the minimum.
        """
        if self.kind == "spec":
            return robustness_of_trace(self.requirement, trace)
        from reports import registry

        checks = registry.evaluate_trace(trace)
        if not checks:
            return float("inf")
        n = len(trace.agents)
        idx = range(n) if self.follower is None else (self.follower,)
        return float(min(registry.robustness(checks, self.bound_id, i) for i in idx))


def parse_objective(base, bound=None, spec=None, option="--bound"):
    """The objective of ``--bound ID[:FOLLOWER]`` or ``--spec FORMULA``.

    Parameters
    ----------
    base : formation_model.Scenario
    bound, spec : str or None
        Exactly one of them.
    option : str
        The option that gave ``bound``, named in errors (``--rare`` for rare
        events).

    Returns
    -------
    Objective

    Raises
    ------
    FalsifyError
        Neither or both given, unknown bound id (the known ids listed),
        follower out of range.
    campaigns.stl.SpecError
        A formula that does not parse, an unknown signal (signals listed).
    """
    if (bound is None) == (spec is None):
        raise FalsifyError(f"{option}/--spec", (bound, spec), f"give exactly one of {option} ID[:FOLLOWER] "
                           "and --spec FORMULA")
    if spec is not None:
        return Objective("spec", spec, requirement=compile_requirement(spec, base.n_followers,
                                                                         base.params["t_s"],
                                                                         horizon=base.duration))
    from reports import registry

    bound_id, sep, fol = str(bound).partition(":")
    ids = [b.id for b in registry.BOUNDS]
    if bound_id not in ids:
        raise FalsifyError(option, bound, f"unknown bound id; known: {', '.join(ids)}")
    follower = None
    if sep:
        n = base.n_followers
        if not fol.isdigit() or not int(fol) < n:
            raise FalsifyError(option, bound, f"FOLLOWER must be an integer 0..{n - 1} (0-based)")
        follower = int(fol)
    return Objective("bound", str(bound), bound_id, follower)


# -- the problem and its seam to the simulator --------------------------------------------------


def simulate_runs(scenarios, semantics, reduce=None):
    """Simulate several scenarios; the one place falsification runs the model.

    Parameters
    ----------
    scenarios : sequence of formation_model.Scenario
        Of one shape (the points of one search space around one base).
    semantics : {'sampled', 'continuous'}
    reduce : callable, optional
        ``reduce(trace) -> row``, applied to each trace as soon as it is
        built (memory then holds one chunk of runs); default: keep the traces.

    Returns
    -------
    list
        One row (or trace) per scenario, in order. Sampled-data runs go
        through the batched simulation (:func:`formation_model.simulate_batch`,
        each trace bit-identical to the run alone); continuous-time runs one
        at a time.
    """
    scenarios = list(scenarios)
    reduce = (lambda trace: trace) if reduce is None else reduce
    if not scenarios:
        return []
    if semantics == "sampled":
        sampled = [dataclasses.replace(sc, semantics="sampled") for sc in scenarios]
        return simulate_batch(sampled, reduce=lambda trace, sc: reduce(trace))
    return [reduce(simulate_scenario(sc, semantics=semantics)) for sc in scenarios]


@dataclass(frozen=True)
class FalsifySpec(KeyedSpec):
    """What decides the results of a falsification (JSON-able; :meth:`key` names its store).

    Attributes
    ----------
    scenario : dict
        Raw base scenario (``formation_model.scenario.to_raw``), overrides applied.
    semantics : str
    over : tuple of str
        Search space specs (:func:`campaigns.space.parse_space`).
    bound, spec : str or None
        The objective (exactly one).
    optimizer : str
    budget : int
        Simulations per trial.
    trials : int
    seed : int
    """

    scenario: dict
    semantics: str
    over: tuple
    bound: str | None
    spec: str | None
    optimizer: str
    budget: int
    trials: int
    seed: int
    kind: str = "falsify"
    version: int = SPEC_VERSION
    #: Key of a stored trial document that holds its index (campaigns.store checks it against
    #: the chunk's range); a class attribute, not a field: not part of the spec nor of its key.
    STORE_INDEX = "trial"

    def to_dict(self):
        """JSON-able dict (recorded in the store and in ``falsification.json``)."""
        d = asdict(self)
        d["over"] = list(self.over)
        return d

    @classmethod
    def from_dict(cls, d):
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["over"] = tuple(d["over"])
        return cls(**d)


class Problem:
    """A falsification problem ready to evaluate points (built from a :class:`FalsifySpec`).

    Raises
    ------
    FalsifyError, campaigns.space.SpaceError, campaigns.stl.SpecError
        On construction: every input is checked before any run.
    """

    def __init__(self, spec):
        if spec.optimizer not in OPTIMIZERS:
            raise FalsifyError("--optimizer", spec.optimizer, f"must be one of {', '.join(OPTIMIZERS)}")
        for name, value, low in (("--budget", spec.budget, 1), ("--trials", spec.trials, 1),
                                 ("--seed", spec.seed, 0)):
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise FalsifyError(name, value, f"must be an integer >= {low}")
        if spec.optimizer == "cma":
            try:
                import cma  # noqa: F401
            except ImportError:
                raise FalsifyError("--optimizer", "cma", "needs the 'cma' package (pip install cma, or the "
                                   "project's 'cma' extra)") from None
        self.spec = spec
        self.base = scenario_mod.from_dict(spec.scenario)
        self.space = parse_space(spec.over, self.base, allow_disturbance=True)
        if self.space.dimension == 0:
            raise FalsifyError("--over", list(spec.over), "the search space has no coordinate: give poses=M, "
                               "headings=A, NAME=LO:HI or disturbance=K")
        self.objective = parse_objective(self.base, spec.bound, spec.spec)

    def scenario(self, point):
        """The validated scenario of a point of the space (its coordinates in their units)."""
        return self.space.apply(self.base, point)

    def evaluate_unit(self, U):
        """Batch objective of the optimizers: points of the unit cube -> (robustness, statuses)."""
        points = self.space.from_unit(np.asarray(U, float))
        scenarios, statuses = [], []
        for p in points:
            try:
                scenarios.append(self.scenario(p))
                statuses.append(None)
            except ScenarioError as exc:
                # Only a degenerate corner (two robots moved onto each other)
                # can be invalid; it cannot falsify anything.
                scenarios.append(None)
                statuses.append(f"invalid: {exc}")
        rows = iter(simulate_runs([s for s in scenarios if s is not None], self.spec.semantics,
                                  lambda trace: (self.objective.robustness(trace), trace.status)))
        rob = np.full(len(points), np.inf)
        for k, sc in enumerate(scenarios):
            if sc is not None:
                rob[k], statuses[k] = next(rows)
        return rob, statuses


# -- trials ------------------------------------------------------------------------------------


@dataclass
class TrialResult:
    """One trial (one search from its own seed).

    Attributes
    ----------
    trial : int
    falsified : bool
    simulations : int
        Simulations up to and including the falsifying one (the budget when
        not falsified).
    best_robustness : float
    time_s : float
        Wall time of the trial [s].
    point : dict
        Coordinates of the best point, by name (the falsifying one when falsified).
    history : list of dict
        ``index``, ``point`` (list), ``robustness``, ``status`` of every simulation.
    """

    trial: int
    falsified: bool
    simulations: int
    best_robustness: float
    time_s: float
    point: dict
    history: list = field(default_factory=list)

    def to_dict(self):
        """JSON-able dict (the store's trial file)."""
        return asdict(self)


def trial_seeds(seed, trials):
    """``SeedSequence(seed).spawn(trials)``: trial ``t`` uses element ``t``."""
    return np.random.SeedSequence(seed).spawn(trials)


def run_trial(spec_dict, t, problem=None, progress=None):
    """Run trial ``t`` of a falsification (a job: picklable arguments).

    Parameters
    ----------
    spec_dict : dict
        :meth:`FalsifySpec.to_dict`.
    t : int
    problem : Problem, optional
        Already built (in-process runs).
    progress : callable, optional
        ``progress(k)`` after each batch of ``k`` simulations.

    Returns
    -------
    dict
        :meth:`TrialResult.to_dict`.
    """
    spec = FalsifySpec.from_dict(spec_dict)
    problem = Problem(spec) if problem is None else problem
    rng = np.random.default_rng(trial_seeds(spec.seed, spec.trials)[t])
    start = time.perf_counter()
    res = search(spec.optimizer, problem.evaluate_unit, problem.space.dimension, spec.budget, rng, progress)
    elapsed = time.perf_counter() - start
    pts = problem.space.from_unit(res.points) if res.evaluations else np.empty((0, problem.space.dimension))
    history = [{"index": k, "point": pts[k].tolist(), "robustness": float(res.robustness[k]),
                "status": res.extras[k]} for k in range(res.evaluations)]
    best = problem.space.from_unit(res.best_point).tolist() if res.best_point is not None else None
    point = dict(zip(problem.space.names, best)) if best is not None else {}
    return TrialResult(t, res.falsified, res.evaluations, res.best_robustness, elapsed, point,
                       history).to_dict()


@dataclass
class FalsificationResult:
    """All trials of a falsification and what the outputs need."""

    spec: FalsifySpec
    trials: list
    problem: Problem
    computed: int = 0

    @property
    def falsified(self):
        """Whether any trial found a run of negative robustness."""
        return any(tr["falsified"] for tr in self.trials)

    def best(self):
        """``(trial dict, point array)`` of the lowest robustness over all trials."""
        tr = min(self.trials, key=lambda d: d["best_robustness"])
        return tr, np.array([tr["point"][n] for n in self.problem.space.names], float)


def run_falsification(spec, store=None, *, workers=1, scheduler=None, progress=False):
    """Run (or resume) every trial of a falsification.

    Parameters
    ----------
    spec : FalsifySpec
    store : campaigns.store.Store, optional
        Finished trials are read from and written to it (chunk ``(t, t+1)``).
    workers : int or None
        ``1``: in-process; otherwise Dask worker processes, one trial per task
        (:class:`campaigns.execute.JobRunner`, the runner of the campaigns' chunks).
    scheduler : str, optional
        An existing Dask scheduler's address.
    progress : bool
        A tqdm bar over simulations on stderr.

    Returns
    -------
    FalsificationResult

    Raises
    ------
    FalsifyError, SpaceError, SpecError
        Before any run.
    KeyboardInterrupt
        After stopping the workers; stored trials stay valid.
    """
    from tqdm import tqdm

    problem = Problem(spec)
    spec_dict = spec.to_dict()
    results = {}
    todo = []
    for t in range(spec.trials):
        if store is not None and store.done(t, t + 1):
            results[t] = store.read([(t, t + 1)])[0]
        else:
            todo.append(t)
    bar = tqdm(total=spec.budget * spec.trials, unit="sim", desc=f"falsify ({spec.optimizer})",
               disable=not progress, dynamic_ncols=True)
    bar.update(sum(spec.budget for _ in results))

    shown = 0  # simulations of the trial running in this process already on the bar

    def simulated(k):
        nonlocal shown
        shown += k
        bar.update(k)

    def finished(t, doc):
        nonlocal shown
        results[t] = doc
        if store is not None:
            store.write(t, t + 1, [doc])
        # A trial that stops early frees the rest of its budget.
        bar.update(spec.budget - shown)
        shown = 0

    try:
        with JobRunner(workers, scheduler) as runner:
            # In this process a trial reuses the problem built above and moves the bar after each
            # batch of simulations; a Dask task builds its own and the bar moves when it finishes.
            jobs = ((f"trial-{spec.key()[:12]}-{t}", run_trial,
                     (spec_dict, t, problem, simulated) if runner.in_process else (spec_dict, t), t)
                    for t in todo)
            runner.run(jobs, finished)
    finally:
        bar.close()
    return FalsificationResult(spec, [results[t] for t in range(spec.trials)], problem, len(todo))


# -- statistics and files ----------------------------------------------------------------------


def summarize(result, provenance=None):
    """The ``falsification.json`` document.

    Returns
    -------
    dict
        ``falsified``, ``trials`` (``falsified``, ``simulations``,
        ``best_robustness``, ``time_s``, ``point`` per trial),
        ``falsification_rate``, ``mean_simulations`` and
        ``median_simulations`` (over falsified trials; ``None`` when none
        was), ``optimizer``, ``budget``, ``objective``, ``space``,
        ``semantics``, ``seed``, ``spec_key``, ``provenance``.
    """
    trials = [{k: tr[k] for k in ("falsified", "simulations", "best_robustness", "time_s", "point")}
              for tr in result.trials]
    sims = [tr["simulations"] for tr in result.trials if tr["falsified"]]
    spec = result.spec
    return jsonio.to_jsonable({
        "falsified": result.falsified,
        "trials": trials,
        "falsification_rate": len(sims) / len(trials),
        "mean_simulations": float(np.mean(sims)) if sims else None,
        "median_simulations": float(np.median(sims)) if sims else None,
        "optimizer": spec.optimizer,
        "budget": spec.budget,
        "objective": {"kind": result.problem.objective.kind, "text": result.problem.objective.text},
        "space": {"specs": list(spec.over), "names": result.problem.space.names,
                  "bounds": result.problem.space.bounds.tolist()},
        "semantics": spec.semantics,
        "seed": spec.seed,
        "spec_key": spec.key(),
        "provenance": provenance,
    })


def _csv(rows, header):
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def history_csv(result):
    """``history.csv``: ``trial, index, point, robustness, status`` of every simulation.

    ``point`` is the JSON list of the coordinates (names in
    ``falsification.json`` ``space.names``); floats are written with
    ``repr`` (exact round trip).
    """
    rows = [(tr["trial"], h["index"], json.dumps(h["point"]), repr(float(h["robustness"])), h["status"])
            for tr in result.trials for h in tr["history"]]
    return _csv(rows, ("trial", "index", "point", "robustness", "status"))


def validation_csv(result):
    """``validation.csv`` in the ARCH-COMP style: ``system, property, simulations, time, falsified, input``.

    One row per trial; ``input`` is the best point as ``name=value``
    pairs separated by spaces.
    """
    system = f"{result.problem.base.name}/{result.spec.semantics}"
    rows = [(system, result.problem.objective.text, tr["simulations"], f"{tr['time_s']:.3f}",
             "yes" if tr["falsified"] else "no",
             " ".join(f"{k}={v!r}" for k, v in tr["point"].items())) for tr in result.trials]
    return _csv(rows, ("system", "property", "simulations", "time", "falsified", "input"))


def falsifying_scenario(result):
    """The scenario of the best run over all trials (``falsifying.toml``), and its robustness."""
    tr, point = result.best()
    sc = dataclasses.replace(result.problem.scenario(point), semantics=result.spec.semantics,
                             name=f"{result.problem.base.name} falsifying (trial {tr['trial']})")
    return sc, tr["best_robustness"]



def robustness_figure(result):
    """Robustness against simulations, one line per trial (a ``matplotlib.figure.Figure``).

    Each trial shows the lowest robustness found so far after ``k``
    simulations; the requirement is falsified where a line crosses zero.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.add_subplot()
    for tr in result.trials:
        r = np.array([h["robustness"] for h in tr["history"]], float)
        if not r.size:
            continue
        ax.step(np.arange(1, r.size + 1), np.minimum.accumulate(r), where="post",
                label=f"trial {tr['trial']}" + (" (falsified)" if tr["falsified"] else ""))
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("simulations")
    ax.set_ylabel("lowest robustness so far")
    ax.set_title(f"{result.problem.objective.text} — {result.spec.optimizer}, budget {result.spec.budget}")
    if len(result.trials) <= 10:
        ax.legend(fontsize="small")
    return fig


def report_markdown(result, doc):
    """``report.md``: the statistics, one row per trial, and the figure (:func:`reports.page.page_markdown`)."""
    from reports.page import Bullets, Image, page_markdown, text_table

    facts = Bullets((
        f"falsified: **{'yes' if doc['falsified'] else 'no'}**, rate {doc['falsification_rate']:.0%} "
        f"over {len(doc['trials'])} trials",
        (f"simulations of falsified trials: mean {doc['mean_simulations']:g}, median "
         f"{doc['median_simulations']:g}" if doc["falsified"] else "no trial was falsified"),
        f"best robustness {doc.get('best_robustness')} (the run of `falsifying.toml`), replayed: "
        f"{doc.get('replay_robustness')}"))
    # untitled: the trials follow the statistics they are counted in
    trials = text_table("", ["trial", "falsified", "simulations", "best robustness", "time [s]"],
                        [[k, "yes" if tr["falsified"] else "no", tr["simulations"], tr["best_robustness"],
                          f"{tr['time_s']:.2f}"] for k, tr in enumerate(doc["trials"])])
    return page_markdown(f"Falsification of `{doc['objective']['text']}`", [
        f"Scenario `{result.problem.base.name}`, {doc['semantics']} semantics; search space "
        f"`{' '.join(doc['space']['specs'])}` ({len(doc['space']['names'])} coordinates); optimizer "
        f"`{doc['optimizer']}`, budget {doc['budget']} simulations per trial, seed {doc['seed']}.",
        facts, trials, Image(Path("figures/robustness.png"), "robustness against simulations"),
        "The best run's bound report: [falsifying/report.md](falsifying/report.md)."])
