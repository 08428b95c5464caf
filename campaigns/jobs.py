"""The campaign spec and the per-run job: a scenario, simulated, reduced to a row.

:class:`CampaignSpec` is everything that decides the results of a campaign
(base scenario, semantics, perturbations, campaign seed, grid, chunk size);
its :meth:`~CampaignSpec.key` names the result store. :func:`run_chunk` is
the one place where campaigns simulate: it builds the scenario of every run
index (:func:`scenario_of_run`), simulates it, and reduces the trace to a row
(:func:`reduce_trace`; a sampled chunk's traces together, :mod:`campaigns.monitor`),
so memory stays bounded by one chunk.

Determinism: run ``k`` draws its randomness (disturbance seed, perturbation
point) from ``numpy.random.SeedSequence(campaign_seed, spawn_key=(k,))``,
which is ``SeedSequence(campaign_seed).spawn(n)[k]`` for every ``n > k``. A
row depends only on the spec and ``k``, never on the chunk it ran in, the
worker or the completion order.

References
----------
docs/design.md §11; Guerra et al. 2015 (the bounds, via
:mod:`reports.registry`).
"""

from __future__ import annotations

import copy
import functools
import json
import math
import time
from dataclasses import asdict, dataclass, field

import numpy as np

import hybrid
from formation_model import (scenario as scenario_mod, signals, simulate_batch, simulate_scenario,
                             verify_trace)
from reports import registry

from . import monitor
from .space import parse_space

__all__ = ["CampaignSpec", "RunRecord", "scenario_of_run", "run_chunk", "reduce_trace", "row_columns", "upgrade_rows",
           "chunk_size_for", "checked", "check_row", "EXPLICIT_POINT_KINDS",
           "SPEC_VERSION", "CHECK_RATE", "CHECK_FACTOR", "CHECK_STREAM",
           "SEED_LIMIT", "CHUNK_SAMPLES", "BATCH_RUNS", "MAX_CHUNK_RUNS"]

#: Version of the spec and row layout; part of the store key, so a store
#: written by an older layout is never mixed with new rows. Version 2: the
#: engine's sides after sliding exits, the held disturbance and the breaks of
#: continuous time changed what a run is (rows of version 1 are not
#: solutions of the model), and the spec gained ``check_rate``. Rows read by
#: :func:`upgrade_rows` may still lack ``BOUND_i_applied`` (derived exactly).
SPEC_VERSION = 2
#: Default fraction of runs whose trace is checked to be a solution of the
#: model (``formation_model.verify_trace``; docs/design.md §6 and §11), by
#: semantics. The check costs more than a run: a sampled ``paper`` run in a
#: batch takes ~0.1 s of a worker and its check ~1.5 s (every sample re-derived
#: with the plain plant); a continuous run takes 5-20 s and its check 1-4x that
#: (the Filippov flow inside DOP853). Hence a stated random subset.
CHECK_RATE = {"sampled": 0.02, "continuous": 0.1}
#: Residual bound of the check in campaigns, in units of the trace's ``atol +
#: rtol |x|`` (continuous; sampled steps are compared to round-off). The
#: nominal continuous ``paper`` trace at ``rtol = atol = 1e-6`` (one trace,
#: x86_64) reaches 100-330 over one sample where the flow is not Lipschitz
#: (the differentiator's ``|e|^(1/2)``, ``|e|^(3/4)`` terms, omega saturated
#: in avoidance): RK45's own error there, proportional to the tolerance (318,
#: 3.1, 0.03 at 1e-6, 1e-8, 1e-10 for the sample at 14.33 s). The wrong side
#: after a sliding exit gave 1e4 and more on the same run.
CHECK_FACTOR = 1000.0
#: First spawn-key entry of the streams that pick the checked runs: apart
#: from every run's own stream ``(k,)`` (run indices stay below it).
CHECK_STREAM = 2 ** 31
#: Disturbance seeds are drawn in ``[0, SEED_LIMIT)``: the scenario schema
#: wants a non-negative integer, and 2**31 keeps it a TOML/JSON-safe int.
SEED_LIMIT = 2 ** 31
#: Samples of simulated work per chunk (continuous runs, and the floor for
#: sampled ones). A sampled ``paper`` run advances about 5 000 samples per
#: second on this machine (reduction included), so 2 000 samples are ~0.4 s:
#: far above Dask's ~1 ms per task, so scheduling stays cheap (a job of at
#: least ~100 ms, docs/design.md §11).
CHUNK_SAMPLES = 2000
#: Runs per chunk in sampled semantics at least: they share one vectorized
#: batch (formation_model.simulate_batch). Measured per worker on a 2-core
#: x86_64 machine (sampled paper runs, reduction included): 6.4 runs/s in
#: chunks of 16, 9.2 of 32, 12.1 of 64. 32 is also the first look of the
#: sequential stopping rule (campaigns.stats), which a larger chunk would overrun.
BATCH_RUNS = 32
#: Most runs per chunk: bounds the work lost when a chunk is interrupted.
MAX_CHUNK_RUNS = 64
#: Campaign kinds whose run points are given by the caller (:func:`run_chunk`'s
#: ``points``: subset simulation, Saltelli samples; docs/rare-events.md), not drawn
#: from the run's stream; their spaces may hold ``disturbance=K`` coordinates
#: (the limit state must be a function of the point).
EXPLICIT_POINT_KINDS = ("rare", "sensitivity")


@dataclass(frozen=True)
class CampaignSpec:
    """What decides the results of a campaign (JSON-able, hashable by :meth:`key`).

    Attributes
    ----------
    kind : str
        ``ensemble`` or ``sweep``.
    scenario : dict
        Raw base scenario (``formation_model.scenario.to_raw``), overrides applied.
    semantics : str
        ``sampled`` or ``continuous``.
    perturb : tuple of str
        Perturbation specs (:mod:`campaigns.space`).
    seed : int
        Campaign seed.
    chunk_size : int
        Runs per job (part of the store layout).
    grid : tuple of (str, tuple of float)
        Sweep grid (outer product, first name slowest); empty for ensembles.
    runs_per_point : int
        Runs per grid point (sweeps); 0 for ensembles (all runs share one base).
    check_rate : float
        Fraction of runs whose trace is checked to be a solution of the model
        (:func:`checked`), in ``[0, 1]``.
    """

    kind: str
    scenario: dict
    semantics: str
    perturb: tuple
    seed: int
    chunk_size: int
    grid: tuple = ()
    runs_per_point: int = 0
    check_rate: float = 0.0
    version: int = field(default=SPEC_VERSION)

    def to_dict(self):
        """JSON-able dict (``campaign.json`` ``spec``)."""
        d = asdict(self)
        d["perturb"] = list(self.perturb)
        d["grid"] = [[name, list(values)] for name, values in self.grid]
        return d

    @classmethod
    def from_dict(cls, d):
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["perturb"] = tuple(d["perturb"])
        d["grid"] = tuple((name, tuple(float(v) for v in values)) for name, values in d.get("grid", ()))
        return cls(**d)

    def key(self):
        """SHA-256 of the canonical JSON of the spec: the name of its store."""
        return hybrid.jsonio.canonical_key(self.to_dict())

    def grid_points(self):
        """Number of grid points (1 for an ensemble)."""
        return math.prod(len(v) for _, v in self.grid) if self.grid else 1

    def grid_values(self, p):
        """``{name: value}`` of grid point ``p`` (C order: the last name fastest)."""
        idx = np.unravel_index(p, [len(v) for _, v in self.grid])
        return {name: float(values[i]) for (name, values), i in zip(self.grid, idx)}


@dataclass(frozen=True)
class RunRecord:
    """How run ``k`` was made.

    Attributes
    ----------
    run : int
    seed : int
        Disturbance seed of the run.
    point : ndarray
        Perturbation point (``space.names`` order).
    grid : dict
        Grid values of the run's point (empty for ensembles).
    scenario : formation_model.Scenario
    """

    run: int
    seed: int
    point: np.ndarray
    grid: dict
    scenario: object


def chunk_size_for(sc, semantics=None):
    """Runs per job: about :data:`CHUNK_SAMPLES` samples, and at least
    :data:`BATCH_RUNS` runs for sampled semantics (one vectorized batch)."""
    samples = sc.duration / sc.params["t_s"] * max(1, sc.n_followers) / 3
    runs = math.ceil(CHUNK_SAMPLES / samples)
    if (semantics or sc.semantics) == "sampled":
        runs = max(runs, BATCH_RUNS)
    return int(min(MAX_CHUNK_RUNS, max(1, runs)))


@functools.lru_cache(maxsize=64)
def _base(spec_json, p):
    """Base scenario and space of grid point ``p`` (cached per process)."""
    spec = CampaignSpec.from_dict(json.loads(spec_json))
    base = scenario_mod.from_dict(spec.scenario, {"semantics": spec.semantics})
    if spec.grid:
        base = scenario_mod.with_overrides(base, spec.grid_values(p))
    return base, parse_space(spec.perturb, base, allow_disturbance=spec.kind in EXPLICIT_POINT_KINDS)


def scenario_of_run(spec, k, point=None):
    """The scenario of run ``k`` of a campaign.

    Parameters
    ----------
    spec : CampaignSpec
    k : int
        Run index (sweeps: ``point * runs_per_point + r``).
    point : array_like, optional
        The run's perturbation point, given by the caller
        (:data:`EXPLICIT_POINT_KINDS`); default: drawn from the run's stream.

    Returns
    -------
    RunRecord
    """
    p = k // spec.runs_per_point if spec.grid else 0
    base, space = _base(json.dumps(spec.to_dict(), sort_keys=True), p)
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(k,)))
    seed = int(rng.integers(SEED_LIMIT)) if space.seed else int(base.seed)
    point = space.sample(rng) if point is None else np.asarray(point, float)
    sc = space.apply(base, point, seed=seed) if (space.dimension or space.seed) else base
    return RunRecord(k, seed, point, spec.grid_values(p) if spec.grid else {}, sc)


def row_columns(spec):
    """Column names of the rows of a campaign (``runs.csv``)."""
    base, space = _base(json.dumps(spec.to_dict(), sort_keys=True), 0)
    probe = _row_layout(base)
    grid = [name for name, _ in spec.grid]
    return ["run", "seed", *grid, *space.names, "status", "solution_ok", "solution_residual", "solution_violations",
            *probe, "min_separation", "wall_time_s"]


def _row_layout(base):
    cols = []
    for i in range(base.n_followers):
        cols += [f"final_mode_{i}", f"switches_{i}", f"zeno_{i}"]
        for b in registry.BOUNDS:
            cols += [f"{b.id}_{i}_applied", f"{b.id}_{i}_holds", f"{b.id}_{i}_margin"]
    return cols


def reduce_trace(trace):
    """Reduce a trace of the formation model to the verdict part of a row.

    Parameters
    ----------
    trace : hybrid.Trace
        From :func:`formation_model.simulate_scenario`.

    Returns
    -------
    dict
        ``status``; ``solution_ok``, ``solution_residual``,
        ``solution_violations``: ``None`` here (not checked; :func:`run_chunk`
        fills them from :func:`check_row` for the runs :func:`checked`
        picks, and campaigns.stats leaves runs with ``False`` out of every
        verdict); per follower ``i``:
        ``final_mode_i``, ``switches_i``, ``zeno_i``
        (:func:`hybrid.analyze_switching` verdict), and for each bound of
        :data:`reports.registry.BOUNDS` ``BOUND_i_applied`` (bool: the
        registry decided it at least once, i.e. its ``holds`` is not
        ``None``), ``BOUND_i_holds`` (bool, ``None`` if it never applied) and
        ``BOUND_i_margin``; ``min_separation``: the smallest distance of a
        follower to the nearest robot (leader included) or obstacle over the
        run [m].
    """
    sig = signals(trace)
    # solution_ok: not checked here (check_row sets it for the runs checked picks).
    return monitor.row_of(trace, registry.evaluate_trace(trace, signals=sig), sig["clearance"])


def upgrade_rows(rows):
    """Complete rows of a store written before ``solution_ok`` / ``BOUND_i_applied`` (in place).

    ``BOUND_i_applied`` is ``BOUND_i_holds is not None`` (what
    :func:`reduce_trace` writes) and ``solution_ok`` is ``None`` (not
    checked); rows that have them are left as they are.

    Returns
    -------
    list of dict
        ``rows``.
    """
    for r in rows:
        for key in ("solution_ok", "solution_residual", "solution_violations"):
            r.setdefault(key, None)
        for key in [k for k in r if k.endswith("_holds")]:
            r.setdefault(key[:-len("_holds")] + "_applied", r[key] is not None)
    return rows


def checked(spec, k):
    """Whether run ``k`` of a campaign gets the solution check.

    An independent uniform draw per run from
    ``SeedSequence(seed, spawn_key=(CHECK_STREAM, k))`` below
    ``spec.check_rate``: a random subset at the stated rate, the same for
    every chunking, worker and resume.
    """
    if spec.check_rate <= 0.0:
        return False
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(CHECK_STREAM, int(k))))
    return bool(rng.random() < spec.check_rate)


def check_row(trace):
    """The solution-check part of a row: ``solution_ok``, ``solution_residual``
    (worst residual, continuous: units of ``atol + rtol |x|``) and
    ``solution_violations`` (``kind:count`` of each violation kind found)."""
    check = verify_trace(trace, factor=CHECK_FACTOR)
    counts = " ".join(f"{k}:{n}" for k, n in check.counts.items() if n)
    return {"solution_ok": bool(check.ok), "solution_residual": float(check.worst_residual),
            "solution_violations": counts}


def run_chunk(spec_dict, start, stop, points=None, extra=None):
    """Simulate runs ``start .. stop-1`` of a campaign and reduce each to a row.

    The one function through which campaigns simulate (a Dask task, or a
    call in-process with ``--workers 1``). Sampled runs go through
    :func:`formation_model.simulate_batch` (one vectorized pass for the
    chunk, each trace bit-identical to the run alone) and are reduced
    together by :func:`campaigns.monitor.reduce_chunk`; continuous runs one
    after the other, each reduced by :func:`reduce_trace`.

    Parameters
    ----------
    spec_dict : dict
        :meth:`CampaignSpec.to_dict` (plain data, cheap to ship to workers).
    start, stop : int
        Run indices.
    points : array_like, shape (stop - start, dimension), optional
        The runs' perturbation points (:data:`EXPLICIT_POINT_KINDS`); default:
        drawn from each run's stream (:func:`scenario_of_run`).
    extra : callable, optional
        ``extra(trace) -> dict`` of further columns of a row (picklable: a
        Dask task), e.g. an STL robustness (campaigns.rare).

    Returns
    -------
    list of dict
        One row per run (:func:`row_columns`). ``wall_time_s`` is the run's
        share of the chunk's simulation and reduction time [s] (the chunk's
        time divided by its runs for a batch), the only entry that is not
        reproducible.
    """
    spec = CampaignSpec.from_dict(copy.deepcopy(spec_dict))
    _, space = _base(json.dumps(spec.to_dict(), sort_keys=True), 0)
    given = [None] * (stop - start) if points is None else np.asarray(points, float).reshape(stop - start, -1)
    records = [scenario_of_run(spec, k, point) for k, point in zip(range(start, stop), given)]
    t0 = time.perf_counter()
    check = {r.run: checked(spec, r.run) for r in records}

    def reduce(trace, run):
        row = reduce_trace(trace)
        if extra is not None:
            row.update(extra(trace))
        if check[run]:
            row.update(check_row(trace))
        return row
    if spec.semantics == "sampled":
        # The chunk's traces are reduced together (campaigns.monitor: the signals of all its runs
        # in one pass, the rows of reduce_trace value for value); checked ones are checked first.
        traces = simulate_batch([r.scenario for r in records], chunk_size=len(records))
        verdicts = monitor.reduce_chunk(traces)
        for rec, trace, row in zip(records, traces, verdicts):
            if extra is not None:
                row.update(extra(trace))
            if check[rec.run]:
                row.update(check_row(trace))
        del traces
        times = [(time.perf_counter() - t0) / len(records)] * len(records)
    else:
        verdicts, times = [], []
        for r in records:
            t1 = time.perf_counter()
            verdicts.append(reduce(simulate_scenario(r.scenario, semantics="continuous"), r.run))
            times.append(time.perf_counter() - t1)
    rows = []
    for rec, verdict, wall in zip(records, verdicts, times):
        row = {"run": rec.run, "seed": rec.seed, **rec.grid}
        row.update({name: float(v) for name, v in zip(space.names, rec.point)})
        row.update(verdict)
        row["wall_time_s"] = wall
        rows.append(row)
    return rows
