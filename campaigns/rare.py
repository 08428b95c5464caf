"""Rare violations: ``P(robustness < L)`` over a perturbation space by subset simulation.

A plain ensemble of ``N`` runs that sees no violation can only say
``p <= 3.7 / N`` (95 %); a safety argument at ``1e-6`` would need millions of
runs. Subset simulation (Au and Beck 2001) writes the rare event as a chain
of frequent ones, ``P(g < L) = prod_j P(g < gamma_j | g < gamma_{j-1})``, with
intermediate levels ``gamma_1 > gamma_2 > ... > L`` chosen so that each
conditional probability is ``p0`` (0.1), and populations conditioned on each
level grown by Markov chain Monte Carlo: about ``N (1 + (1 - p0) k)``
simulations for ``p ~ p0^k``.

The implementation is OpenTURNS' ``SubsetSampling``. The perturbation
space's coordinates are independent uniforms (:mod:`campaigns.space`); the
algorithm works on standard normals ``u`` mapped onto them by the
iso-probabilistic (Rosenblatt) transform of their joint distribution,
``x = T^{-1}(u)``, and an ``ot.PythonFunction`` with a vectorised
``func_sample`` feeds each batch of points to the batched simulation of the
campaigns (:class:`campaigns.points.PointRunner`: chunks, store, Dask).

The full contract (what is estimated, the interval, the stopping rules, the
messages on bad input) is docs/rare-events.md.

References
----------
S.-K. Au, J. L. Beck, "Estimation of small failure probabilities in high
dimensions by subset simulation", Probabilistic Engineering Mechanics 16
(2001); OpenTURNS ``SubsetSampling``; Guerra et al. 2015 for the bounds.
"""

from __future__ import annotations

import math
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from formation_model import scenario as scenario_mod
from hybrid import jsonio
from hybrid.atomic import atomic_write_text
from hybrid.provenance import provenance

from . import stats
from .execute import check_campaign_size
from .jobs import CampaignSpec, chunk_size_for
from .space import SEED_SPEC, SpaceError, parse_space
from .store import KeyedSpec

__all__ = ["RareSpec", "SubsetResult", "subset_probability", "uniform_distribution", "need_openturns",
           "limit_state_space", "run_rare", "robustness_of_row", "CONDITIONAL_PROBABILITY", "MAX_LEVELS",
           "FAILING_POINTS", "MissingLibrary"]

#: Conditional probability of each level (``p0``): Au and Beck's 0.1, the
#: value for which the coefficient of variation per simulation is near its
#: minimum over 0.1 .. 0.3.
CONDITIONAL_PROBABILITY = 0.1
#: Most levels before a campaign stops: ``p0^12 = 1e-12``, far below any
#: requirement a model of this fidelity can support.
MAX_LEVELS = 12
#: Failing points reported (and exportable), the most likely first.
FAILING_POINTS = 5
#: Outputs beside the store, campaign.json first to go and last to come.
OUTPUTS = ("campaign.json", "runs.csv", "summary.json", "report.html", "report.md", "figures")
#: Version of the spec layout (part of the store key).
SPEC_VERSION = 1
#: The column a rare-event campaign adds to its rows (after ``wall_time_s``).
ROBUSTNESS = "robustness"


class MissingLibrary(SpaceError):
    """An optional library is not installed (one line naming the pip extra; exit 2)."""


def need_openturns():
    """Import OpenTURNS, or raise :class:`MissingLibrary` naming the ``rare`` extra."""
    try:
        import openturns as ot
    except ImportError:
        raise MissingLibrary("--rare", "openturns", "needs OpenTURNS: pip install 'formation-hybrid[rare]'") from None
    return ot


# -- the estimator -----------------------------------------------------------------------------


@dataclass
class SubsetResult:
    """What one subset simulation found.

    Attributes
    ----------
    probability : float
        Estimate of ``P(g < level)``; when the level was not reached, the
        estimate of the last intermediate level's probability (see ``bound``).
    cv : float
        Coefficient of variation of the estimate, Au and Beck's: levels
        independent, chain correlation within a level counted (``gamma_j``).
    cv_upper : float
        Its bound for fully correlated levels, ``sum_j delta_j`` (the
        estimate's spread lies between ``cv`` and ``cv_upper``; measured in
        docs/rare-events.md).
    interval : (float, float)
        Log-normal interval at ``confidence`` from ``cv_upper``:
        ``p exp(+- z sqrt(log(1 + cv_upper^2)))``.
    reached : bool
        Whether the last population reached ``level``.
    bound : float or None
        When not reached: ``P(g < gamma_{k-1}) * CP_upper(m, N)``, an upper
        bound at ``confidence`` of ``P(g < level)`` given the intermediate
        estimates (``m`` points of the last population below ``level``).
    simulations : int
    levels : list of float
        Intermediate thresholds ``gamma_j`` (the last is ``level`` when reached).
    level_probabilities : list of float
        ``P(g < gamma_j)`` estimates.
    failing : list of dict
        The most likely failing points (highest standard normal density
        among the last population's points below ``level``, else its lowest
        robustness): ``point`` (list, the space's units), ``u`` (standard
        normal), ``robustness``, ``run``.
    """

    probability: float
    cv: float
    cv_upper: float
    interval: tuple
    reached: bool
    bound: float | None
    simulations: int
    levels: list
    level_probabilities: list
    failing: list = field(default_factory=list)

    def to_dict(self):
        """JSON-able dict (``summary.json``'s ``rare``)."""
        return jsonio.to_jsonable(asdict(self))


def uniform_distribution(bounds):
    """The joint distribution of independent uniforms on ``bounds`` (``(d, 2)``), an ``ot.Distribution``."""
    ot = need_openturns()
    return ot.JointDistribution([ot.Uniform(float(lo), float(hi)) for lo, hi in np.asarray(bounds, float)])


def subset_probability(func, distribution, level, *, samples, seed, p0=CONDITIONAL_PROBABILITY,
                       max_levels=MAX_LEVELS, confidence=0.95, failing_points=FAILING_POINTS):
    """``P(func(X) < level)`` for ``X ~ distribution``, by OpenTURNS' subset simulation.

    Parameters
    ----------
    func : callable
        ``func(X, U) -> (g, runs)``: ``X`` an ``(n, d)`` array of points of
        the distribution, ``U`` their standard normal images; ``g`` their
        values (``(n,)``, ``+inf`` allowed), ``runs`` a label per point (the
        run index) or ``None``.
    distribution : openturns.Distribution
        Of the inputs (dimension ``d``); its inverse iso-probabilistic
        transform maps the standard normals the algorithm moves.
    level : float
    samples : int
        ``N``, points per level; ``N p0`` must be an integer (the chains).
    seed : int
        ``ot.RandomGenerator.SetSeed``: the same seed, the same points.
    p0 : float
    max_levels : int
    confidence : float
    failing_points : int

    Returns
    -------
    SubsetResult

    Notes
    -----
    OpenTURNS runs its chains ``block size`` at a time; the block is the
    number of chains ``N p0`` and the outer sampling ``1 / p0`` (a block of
    ``N`` with one outer step gave estimates spread 7x wider than the
    coefficient of variation it reported: docs/rare-events.md).
    """
    ot = need_openturns()
    from scipy.stats import norm

    d = distribution.getDimension()
    chains = int(round(samples * p0))
    inverse = distribution.getInverseIsoProbabilisticTransformation()
    labels = {}
    history_g = []

    def g_sample(U):
        U = np.asarray(U, float).reshape(-1, d)
        X = np.asarray(inverse(ot.Sample(U)), float).reshape(-1, d)
        g, runs = func(X, U)
        g = np.asarray(g, float).reshape(-1)
        for u, r in zip(U, runs if runs is not None else [None] * len(g)):
            labels[u.tobytes()] = r
        # OpenTURNS takes no infinity: a run that cannot violate the requirement gets a robustness
        # above every finite one (it is never below a level nor chosen as one before the finite ones).
        g = np.where(np.isposinf(g), np.finfo(float).max, g)
        history_g.append(g)
        return g.reshape(-1, 1)

    ot.RandomGenerator.SetSeed(int(seed) % (2 ** 32))
    model = ot.PythonFunction(d, 1, func_sample=g_sample)
    event = ot.ThresholdEvent(ot.CompositeRandomVector(model, ot.RandomVector(ot.Normal(d))), ot.Less(),
                              float(level))
    algo = ot.SubsetSampling(event)
    algo.setConditionalProbability(p0)
    algo.setBlockSize(chains)
    algo.setMaximumOuterSampling(int(round(1 / p0)))
    # Below this probability of a level OpenTURNS gives up (NotDefinedException): at most max_levels levels.
    algo.setMinimumProbability(p0 ** max_levels * (1 - 1e-9))
    algo.setKeepSample(True)
    try:
        algo.run()
    except RuntimeError as exc:  # max_levels levels without reaching L: the populations say the rest
        if "too small" not in str(exc):
            raise
    levels = [float(v) for v in algo.getThresholdPerStep()]
    probs = [float(v) for v in algo.getProbabilityEstimatePerStep()]
    gammas = [float(v) for v in algo.getGammaPerStep()]
    # The estimate is made here from the kept populations (chain states, a refused move repeating
    # the state; not the proposals evaluated): OpenTURNS' bookkeeping of its last step is not to be
    # trusted (with few chains it runs a population it then does not record, or records a
    # "level" whose conditional fraction is below p0: docs/rare-events.md). Population P (the
    # last kept) is conditioned on g < gamma_{P-1}; P(g < L) is P(g < gamma_{P-1}) times the
    # fraction m / N of it below L.
    populations = int(algo.getStepsNumber())
    last_u = np.asarray(algo.getInputSample(populations - 1, algo.BOTH), float).reshape(-1, d)
    last_g = np.asarray(algo.getOutputSample(populations - 1, algo.BOTH), float).reshape(-1)
    below = last_g < level
    m = int(below.sum())
    levels = levels[:populations - 1]
    before = probs[populations - 2] if populations > 1 else 1.0
    reached = m > 0
    # Au-Beck: delta_j^2 = (1 - c_j) / (c_j N) (1 + gamma_j), c_j the conditional fraction of level j,
    # gamma_j the correlation of its chains (0 for the first, independent population).
    cond = [probs[0] if populations > 1 else m / len(last_g)]
    cond += [probs[j] / probs[j - 1] for j in range(1, populations - 1)]
    if populations > 1:
        cond.append(m / len(last_g))
    deltas = [math.sqrt((1 - c) / (c * samples) * (1 + (gammas[j] if 0 < j < len(gammas) else 0.0)))
              for j, c in enumerate(cond) if c > 0]
    z = float(norm.ppf(0.5 + confidence / 2))
    bound = None
    if reached:
        p = before * m / len(last_g)
        levels.append(float(level))
        probs = probs[:populations - 1] + [p]
        cv = float(math.sqrt(sum(x * x for x in deltas)))
        cv_upper = float(sum(deltas))
        s = math.sqrt(math.log1p(cv_upper ** 2))
        interval = (p * math.exp(-z * s), p * math.exp(z * s))
    else:
        # None of the last population is below L: the Clopper-Pearson bound of that fraction.
        p = before
        bound = before * stats.clopper_pearson(0, len(last_g), confidence)[1]
        probs = probs[:populations - 1]
        cv = float(math.sqrt(sum(x * x for x in deltas)))
        cv_upper = float(sum(deltas))
        interval = (0.0, bound)
    # Most likely failing points: highest standard normal density among the distinct points below L
    # (a chain repeats a point whose move was refused); not reached: the lowest robustness.
    distinct = {u.tobytes(): k for k, u in enumerate(last_u)}
    keys = sorted(distinct.values(), key=lambda k: float(last_u[k] @ last_u[k]) if reached else last_g[k])
    pick = [k for k in keys if below[k] or not reached][:failing_points]
    X = np.asarray(inverse(ot.Sample(last_u[pick])), float).reshape(len(pick), d) if pick else []
    failing = [{"point": X[n].tolist(), "u": last_u[k].tolist(),
                "robustness": float(last_g[k]) if last_g[k] < np.finfo(float).max else math.inf,
                "run": labels.get(last_u[k].tobytes())} for n, k in enumerate(pick)]
    simulations = int(sum(len(g) for g in history_g))
    return SubsetResult(p, cv, cv_upper, interval, reached, bound, simulations, levels, probs, failing)


# -- the campaign ------------------------------------------------------------------------------


@dataclass(frozen=True)
class RareSpec(KeyedSpec):
    """What decides a rare-event campaign (its store key).

    Attributes
    ----------
    campaign : dict
        :meth:`campaigns.jobs.CampaignSpec.to_dict` (kind ``rare``).
    bound, spec : str or None
        The objective (exactly one): ``ID[:FOLLOWER]`` or an STL formula.
    level : float
        ``L`` of ``P(robustness < L)``.
    samples : int
        ``N`` per level (``--runs``).
    p0 : float
    max_levels : int
    """

    campaign: dict
    bound: str | None
    spec: str | None
    level: float
    samples: int
    p0: float = CONDITIONAL_PROBABILITY
    max_levels: int = MAX_LEVELS
    kind: str = "rare"
    version: int = SPEC_VERSION

    def to_dict(self):
        """JSON-able dict (the store's ``spec.json``)."""
        return asdict(self)


def limit_state_space(perturb, base):
    """The space of a rare-event or sensitivity campaign: every coordinate a uniform of positive width.

    Raises
    ------
    SpaceError
        ``seed`` (a drawn disturbance seed makes the robustness random at a
        point; ``disturbance=K`` makes the disturbance coordinates), no
        coordinate, or a coordinate of zero width.
    """
    if SEED_SPEC in [str(s).strip() for s in perturb]:
        raise SpaceError("--perturb", SEED_SPEC, "the robustness must be a function of the point: vary the "
                         "disturbance with disturbance=K (K held values per follower and channel)")
    space = parse_space(perturb, base, allow_disturbance=True)
    if space.dimension == 0:
        raise SpaceError("--perturb", list(perturb), "no coordinate: give poses=M, headings=A, NAME=LO:HI or "
                         "disturbance=K")
    flat = [d.name for d in space.dims if not d.hi > d.lo]
    if flat:
        raise SpaceError("--perturb", ", ".join(flat), "a coordinate of zero width (LO = HI) is no uncertainty: "
                         "set it with --set NAME=VALUE")
    return space


class _SpecRobustness:
    """``extra`` of :func:`campaigns.jobs.run_chunk`: the STL robustness of a trace (picklable)."""

    def __init__(self, requirement):
        self.requirement = requirement

    def __call__(self, trace):
        from .stl import robustness_of_trace

        r = float(robustness_of_trace(self.requirement, trace))
        # The store writes non-finite floats as null: keep the sign of an infinite robustness.
        return {ROBUSTNESS: r if math.isfinite(r) else repr(r)}


def robustness_of_row(row, objective, schema):
    """The robustness of a run's row for an objective (:func:`campaigns.falsify.parse_objective`).

    A bound: its margin (``+inf`` where it never applied), the minimum over
    followers without ``:FOLLOWER``; a formula: the row's ``robustness``
    (:data:`ROBUSTNESS`). ``schema``: the campaign's :class:`campaigns.rows.RowSchema`.
    """
    if objective.kind == "spec":
        r = row[ROBUSTNESS]
        return float(r) if r is not None else math.nan
    idx = range(schema.n_followers) if objective.follower is None else (objective.follower,)
    margins = [row.get(schema.margin(objective.bound_id, i)) for i in idx]
    return min(math.inf if m is None else float(m) for m in margins)


def _check_args(runs, level, p0, max_levels, confidence):
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise SpaceError("--runs", runs, "must be an integer >= 1 (samples per level)")
    if not (isinstance(level, (int, float)) and math.isfinite(level)):
        raise SpaceError("--level", level, "must be a finite number")
    if not 0 < p0 < 1:
        raise SpaceError("p0", p0, "must satisfy 0 < p0 < 1")
    chains = runs * p0
    if abs(chains - round(chains)) > 1e-9 or round(chains) < 2:
        step = round(1 / p0)
        raise SpaceError("--runs", runs, f"must be a multiple of 1/p0 = {step} and at least {2 * step} "
                         f"(N p0 Markov chains per level, at least 2)")
    if isinstance(max_levels, bool) or not isinstance(max_levels, int) or max_levels < 1:
        raise SpaceError("--max-levels", max_levels, "must be an integer >= 1")
    if not 0 < confidence < 1:
        raise SpaceError("--confidence", confidence, "must satisfy 0 < confidence < 1")


def plain_mc_runs(p, cv):
    """Runs plain Monte Carlo needs for coefficient of variation ``cv`` at ``p``: ``(1 - p) / (p cv^2)``."""
    # round-off of cv^2 must not turn N into N + 1 (a plain Monte Carlo estimate gives back its N)
    return math.inf if p <= 0 or cv <= 0 else math.ceil((1 - p) / (p * cv * cv) * (1 - 1e-12))


def run_rare(base, *, out, runs, level=0.0, bound=None, spec=None, perturb=(), semantics=None, seed=0,
             p0=CONDITIONAL_PROBABILITY, max_levels=MAX_LEVELS, confidence=0.95, workers=None, scheduler=None,
             force=False, progress=True, check_rate=None, yes=False):
    """Estimate ``P(robustness < level)`` over a perturbation space and write the campaign's outputs.

    Parameters
    ----------
    base : formation_model.Scenario
    out : path-like
        Campaign folder: ``store/`` (resumed by the same call), ``runs.csv``
        (every simulated run, with its ``robustness``), ``summary.json``,
        ``report.html`` / ``report.md`` / ``figures/``, ``campaign.json``.
    runs : int
        ``N``, samples per level.
    level : float
        ``L`` [unit of the bound or formula].
    bound, spec : str
        ``ID[:FOLLOWER]`` of :mod:`reports.registry` or an STL formula
        (:mod:`campaigns.stl`); exactly one.
    perturb : sequence of str
        ``poses=M``, ``headings=A``, ``NAME=LO:HI``, ``disturbance=K``
        (:func:`limit_state_space`).
    semantics, seed, workers, scheduler, force, progress, check_rate, yes
        As :func:`campaigns.ensemble.run_ensemble`; ``seed`` also seeds
        OpenTURNS (deterministic points).
    p0, max_levels, confidence
        See :func:`subset_probability`.

    Returns
    -------
    dict
        The ``summary.json`` document: ``rare`` (:class:`SubsetResult`),
        ``messages`` (level not reached; plain Monte Carlo cheaper),
        ``plain_mc_runs``, ``objective``, ``level``, cost.

    Raises
    ------
    formation_model.ScenarioError, campaigns.store.StoreError, MissingLibrary
        Bad input, before any run.
    """
    from .falsify import parse_objective
    from .points import PointRunner
    from .store import Store

    need_openturns()
    _check_args(runs, level, p0, max_levels, confidence)
    objective = parse_objective(base, bound, spec, option="--rare")
    from .ensemble import check_rate_of, seed_and_semantics

    seed, sem = seed_and_semantics(base, seed, semantics)
    space = limit_state_space(perturb, base)

    rate = check_rate_of(check_rate, sem)
    check_campaign_size("--runs x levels", runs * max_levels, base, sem, yes)
    campaign = CampaignSpec("rare", scenario_mod.to_raw(base), sem, space.specs, int(seed),
                            chunk_size_for(base, sem), check_rate=rate, parsed_space=space)
    schema = campaign.schema.with_extra(ROBUSTNESS)
    rspec = RareSpec(campaign.to_dict(), bound, spec, float(level), runs, float(p0), int(max_levels))
    store = Store(out, rspec, force=force)
    out = Path(out)
    extra = _SpecRobustness(objective.requirement) if objective.kind == "spec" else None
    rows = []
    bar = _bar(progress)
    t0 = time.perf_counter()

    def limit_state(X, U):
        got = runner.evaluate(X)
        rows.extend(got)
        g = [robustness_of_row(r, objective, schema) for r in got]
        bad = [r["run"] for r, v in zip(got, g) if math.isnan(v)]
        if bad:
            raise SpaceError("robustness", "nan", f"runs {bad[:5]} have no robustness (status "
                             f"{got[0]['status']!r}); a requirement must have a value on every run")
        return g, [r["run"] for r in got]
    try:
        with PointRunner(campaign, store, workers=workers, scheduler=scheduler, extra=extra,
                         progress=bar.update) as runner:
            result = subset_probability(limit_state, uniform_distribution(space.bounds), float(level),
                                        samples=runs, seed=seed, p0=p0, max_levels=max_levels,
                                        confidence=confidence)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    for r, g in zip(rows, (robustness_of_row(r, objective, schema) for r in rows)):
        r[ROBUSTNESS] = g
    messages = _messages(result, level, runs, max_levels)
    summary = {
        "kind": "rare", "scenario": base.name, "semantics": sem, "perturb": list(space.specs),
        "names": space.names, "seed": seed, "objective": {"kind": objective.kind, "text": objective.text},
        "level": float(level), "samples_per_level": runs, "p0": p0, "max_levels": max_levels,
        "confidence": confidence, "rare": result.to_dict(),
        "plain_mc_runs": plain_mc_runs(result.probability, result.cv) if result.reached else None,
        "messages": messages, "solution_failed": stats.solution_failed(rows),
        "wall_time_s": wall, "runs_computed": runner.computed, "store_key": store.key,
        "method": ("subset simulation (OpenTURNS SubsetSampling, modified Metropolis chains in standard "
                   "normal space, inputs the space's independent uniforms via the inverse Rosenblatt transform)"),
        "provenance": provenance(),
    }
    store.open()
    for name in OUTPUTS:
        _remove(out / name)
    from .ensemble import write_runs_csv

    write_runs_csv(out / "runs.csv", schema, rows)
    atomic_write_text(out / "summary.json", jsonio.dumps(summary) + "\n")
    _write_report(out, summary)
    doc = {"kind": "rare", "store_key": store.key, "spec": campaign.to_dict(), "rare": rspec.to_dict(),
           "provenance": provenance()}
    atomic_write_text(out / "campaign.json", jsonio.dumps(doc) + "\n")
    return summary


def _bar(progress):
    """A tqdm bar of runs (no total: the number of levels is found on the way)."""
    from tqdm import tqdm

    return tqdm(total=None, unit="run", desc="rare", disable=not progress, dynamic_ncols=True)


def _messages(result, level, runs, max_levels):
    """What a reader must be told besides the numbers (docs/rare-events.md, bad input)."""
    out = []
    if not result.reached:
        lowest = f"lowest level {result.levels[-1]:.6g}" if result.levels else "no intermediate level"
        out.append(f"level {level:g} not reached: no population of {runs} runs went below it after "
                   f"{len(result.levels)} intermediate levels ({lowest}); P(robustness < {level:g}) <= "
                   f"{result.bound:.3g} (the estimate of the last level times the Clopper-Pearson bound of its "
                   f"population), stopped there")
    else:
        n_mc = plain_mc_runs(result.probability, result.cv)
        if n_mc <= result.simulations:
            out.append(f"P = {result.probability:.3g} is not rare: plain Monte Carlo (formation ensemble) "
                       f"reaches the same coefficient of variation {result.cv:.2g} with {n_mc} runs, no more "
                       f"than the {result.simulations} simulations used here")
    return out


def _write_report(out, summary):
    """``report.md`` / ``report.html``: the estimate, the levels figure, the levels and failing points tables."""
    from reports.page import figures_folder, new_figure, save_figure

    from .report import write_campaign_page

    folder = figures_folder(out)
    r = summary["rare"]
    fig, ax = new_figure(figsize=(6, 3.5))
    ax.semilogy(range(1, len(r["level_probabilities"]) + 1), r["level_probabilities"], "o-")
    for j, (g, p) in enumerate(zip(r["levels"], r["level_probabilities"])):
        ax.annotate(f"{g:.3g}", (j + 1, p), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set_xlabel("level j")
    ax.set_ylabel("P(robustness < gamma_j)")
    ax.set_title(f"{summary['objective']['text']} < {summary['level']:g}: intermediate levels")
    figs = [save_figure(fig, folder, "levels")]
    obj = summary["objective"]["text"]
    lo, hi = r["interval"]
    head = (f"P({obj} robustness < {summary['level']:g}) = {r['probability']:.3g}, coefficient of variation "
            f"{r['cv']:.2g} (bound for correlated levels {r['cv_upper']:.2g}), {summary['confidence']:g} "
            f"interval [{lo:.3g}, {hi:.3g}]" if r["reached"] else
            f"P({obj} robustness < {summary['level']:g}) <= {r['bound']:.3g} (level not reached)")
    intro = [f"Scenario {summary['scenario']}, {summary['semantics']} semantics, perturbed by "
             f"{', '.join(summary['perturb'])} ({len(summary['names'])} independent uniform coordinates), "
             f"campaign seed {summary['seed']}.", head + ".",
             f"{r['simulations']} simulations ({summary['samples_per_level']} per level, p0 = {summary['p0']:g}, "
             f"{len(r['levels'])} levels); plain Monte Carlo would need "
             f"{summary['plain_mc_runs'] or 'n/a'} runs for the same coefficient of variation.",
             "Method: " + summary["method"] + "; the interval is log-normal from the correlated-levels bound "
             "(docs/rare-events.md).", *summary["messages"]]
    levels = [[j + 1, f"{g:.6g}", f"{p:.3g}"]
              for j, (g, p) in enumerate(zip(r["levels"], r["level_probabilities"]))]
    failing = [[f["run"], f"{f['robustness']:.6g}",
                " ".join(f"{n}={v:.4g}" for n, v in zip(summary["names"], f["point"]))] for f in r["failing"]]
    tables = [("Intermediate levels", ["level", "threshold gamma_j", "P(robustness < gamma_j)"], levels),
              ("Most likely failing points (formation export DIR --run K --out FILE.toml replays one)",
               ["run", "robustness", "point"], failing)]
    write_campaign_page(out, f"Rare event: {summary['scenario']}", intro, figs, tables)


def _remove(path):
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)
