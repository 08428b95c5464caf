"""The campaign spec and the per-run job: a scenario, simulated, reduced to a row.

:class:`CampaignSpec` is everything that decides the results of a campaign
(base scenario, semantics, perturbations, campaign seed, grid, chunk size);
its :meth:`~CampaignSpec.key` names the result store. :func:`run_chunk` is
the one place where campaigns simulate: it builds the scenario of every run
index (:func:`scenario_of_run`), simulates it, and reduces the trace to a row
(:func:`reduce_trace`; a sampled chunk's traces one by one as its batch builds
them, :mod:`campaigns.monitor`), so memory stays bounded by one chunk's batch.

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

import dataclasses
import functools
import json
import math
import time
from dataclasses import InitVar, asdict, dataclass, field
from pathlib import Path

import numpy as np

from hybrid import jsonio
from formation_model import scenario as scenario_mod, signals, simulate_batch, simulate_scenario, verify_traces
from formation_model.simulation import SOLUTION_FACTOR
from reports import registry

from . import monitor
from .rows import SOLUTION_COLUMNS, RowSchema
from .space import parse_space
from .store import SPEC_FILE, STORE_DIR, KeyedSpec

__all__ = ["CampaignSpec", "RunRecord", "scenario_of_run", "run_chunk", "reduce_trace", "upgrade_rows",
           "chunk_size_for", "checked", "check_row", "check_rows", "EXPLICIT_POINT_KINDS",
           "SPEC_VERSION", "CHECK_RATE", "CHECK_FACTOR", "CHECK_STREAM",
           "SEED_LIMIT", "CHUNK_SAMPLES", "SAMPLED_CHUNK_RUNS", "MAX_CHUNK_RUNS", "STATE_PER_FOLLOWER",
           "CHUNK_BYTES_PER_STATE_SAMPLE", "WORKER_BASE_BYTES", "WORKER_MEMORY_BYTES", "chunk_peak_bytes",
           "with_stored_chunk_size"]

#: Version of the spec and row layout; part of the store key, so a store
#: written by an older layout is never mixed with new rows. Version 2: the
#: engine's sides after sliding exits, the held disturbance and the breaks of
#: continuous time changed what a run is (rows of version 1 are not
#: solutions of the model), and the spec gained ``check_rate``. Rows read by
#: :func:`upgrade_rows` may still lack ``BOUND_i_applied`` (derived exactly).
#: The layout itself is :class:`campaigns.rows.RowSchema`.
SPEC_VERSION = 2
#: Default fraction of runs whose trace is checked to be a solution of the
#: model (``formation_model.verify_trace``; docs/design.md §6 and §11), by
#: semantics. The check costs more than a run, hence a stated random subset.
#: Sampled: the picked runs of a chunk are checked together
#: (:func:`check_rows`), at a cost mostly per instant, not per run: in a
#: chunk of 256 ``paper`` runs whose batch took 8.5 s of CPU, checking 5, 26
#: and 51 of them took 1.9, 2.5 and 3.6 s (2-core x86_64, issue 19), so for
#: large campaigns ``--check-rate 0.1`` costs ~2 ms a run more than the
#: default and checks five times as many runs; a small campaign's chunk
#: pays a whole check for its first pick (the default 0.1 made three test
#: files of campaigns 20 % slower). Continuous: a run takes 5-20 s (median 15 s in
#: docs/evidence/continuous, loaded) and with its check 30-160 s (the
#: Filippov flow re-integrated, every sample from the one before it).
CHECK_RATE = {"sampled": 0.02, "continuous": 0.1}
#: Residual bound of the check in campaigns, in units of the trace's ``atol +
#: rtol |x|`` (continuous; sampled steps are compared to round-off): the
#: model's own, the one ``formation verify`` uses (the reason is there).
CHECK_FACTOR = SOLUTION_FACTOR
#: First spawn-key entry of the streams that pick the checked runs: apart
#: from every run's own stream ``(k,)`` (run indices stay below it).
CHECK_STREAM = 2 ** 31
#: Disturbance seeds are drawn in ``[0, SEED_LIMIT)``: the scenario schema
#: wants a non-negative integer, and 2**31 keeps it a TOML/JSON-safe int.
SEED_LIMIT = 2 ** 31
#: Samples of simulated work per chunk of continuous runs. A continuous
#: ``paper`` run advances a few hundred samples per second, so a chunk is far
#: above Dask's ~1 ms per task and scheduling stays cheap (a job of at least
#: ~100 ms, docs/design.md §11). Sampled chunks are sized by memory instead
#: (:func:`chunk_size_for`).
CHUNK_SAMPLES = 2000
#: Most runs per sampled chunk: they share one vectorized batch
#: (formation_model.simulate_batch), which amortises the engine's per-sample
#: Python work. Measured per worker on a 2-core x86_64 machine (sampled
#: ``paper`` runs of 60 s, reduction included, no solution check; loaded, best
#: of 2): ~94 ms a run in chunks of 32, ~91 of 64, ~84 of 128, ~58 of 256.
#: Since each trace is reduced as the batch builds it (:func:`run_chunk`), a
#: chunk of 256 ``paper`` runs keeps its worker at 676 MB (it was 1 039 MB
#: with the chunk's traces all held), below :data:`WORKER_MEMORY_BYTES`; in
#: one process a chunk of 256 took 12.3 s of CPU against 2 x 6.6 s for two of
#: 128, 3 of its runs checked, 1 of theirs (load 2.5-3, issue 19). A
#: power-of-two multiple of the first look (campaigns.stats.FIRST_LOOK):
#: every look from 256 on ends a chunk.
SAMPLED_CHUNK_RUNS = 256
#: Most runs per continuous chunk: bounds the work lost when a chunk is interrupted.
MAX_CHUNK_RUNS = 64
#: State entries of one follower in a run's state vector (pose, and the
#: differentiator's two estimates of the leader's pose;
#: ``formation_model.model.FormationModel.n_state`` is ``9 n``).
STATE_PER_FOLLOWER = 9
#: Peak bytes a sampled chunk holds per run, sample and state entry, beyond
#: the worker's own :data:`WORKER_BASE_BYTES`: the batch's buffers (``x`` is
#: 8 bytes per entry; ``j`` and the modes add ~15 %) and its working arrays;
#: the traces are reduced one at a time as they are built (:func:`run_chunk`),
#: so one trace and its signals at a time. Fit of the peak RSS
#: (``ru_maxrss``) of one chunk of sampled ``paper`` runs of 60 s (6 001
#: samples, 27 entries) in a fresh process (x86_64, issue 19): 476 / 676 MB at
#: 128 / 256 runs, i.e. 1.56 MB a run above 276 MB (9.6 bytes an
#: entry-sample), rounded up.
CHUNK_BYTES_PER_STATE_SAMPLE = 10
#: Resident memory of a worker before its chunk (numpy, numba's kernels, the
#: model and the campaign modules loaded): 271-284 MB measured in-process,
#: rounded up for a Dask worker's own.
WORKER_BASE_BYTES = 300e6
#: Resident memory a worker running one sampled chunk may reach (issue 19:
#: at most 1 GB a worker at any ``--runs``; the margin covers the estimate's error).
WORKER_MEMORY_BYTES = 800e6
#: Campaign kinds whose run points are given by the caller (:func:`run_chunk`'s
#: ``points``: subset simulation, Saltelli samples; docs/rare-events.md), not drawn
#: from the run's stream; their spaces may hold ``disturbance=K`` coordinates
#: (the limit state must be a function of the point).
EXPLICIT_POINT_KINDS = ("rare", "sensitivity")


@dataclass(frozen=True)
class CampaignSpec(KeyedSpec):
    """What decides the results of a campaign (JSON-able, hashable by :meth:`key`).

    The spec also holds what its runs are made of, built once per spec
    object from its fields (:attr:`base`, :attr:`space`, :attr:`schema`):
    pure functions of the spec, so a row still depends only on the spec and
    the run index, and they travel with it to Dask workers (pickled with
    the spec) instead of being parsed again there.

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
    parsed_space : campaigns.space.Space, optional
        The space of ``perturb`` when the caller has parsed it already (from
        the same specs around the same scenario); not a field: :attr:`space`
        is parsed from ``perturb`` without it.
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
    parsed_space: InitVar[object] = None

    def __post_init__(self, parsed_space):
        if parsed_space is not None:
            # frozen: the cached_property's slot is written as functools.cached_property writes it
            self.__dict__["space"] = parsed_space

    @functools.cached_property
    def base(self):
        """The base scenario of the runs (``scenario`` in ``semantics``), built once per spec object."""
        return scenario_mod.from_dict(self.scenario, {"semantics": self.semantics})

    @functools.cached_property
    def space(self):
        """The perturbation space of ``perturb`` around :attr:`base` (:func:`campaigns.space.parse_space`)."""
        return parse_space(self.perturb, self.base, allow_disturbance=self.kind in EXPLICIT_POINT_KINDS)

    @functools.cached_property
    def schema(self):
        """The :class:`campaigns.rows.RowSchema` of the campaign's rows (``runs.csv`` columns)."""
        return RowSchema.of(self.base.n_followers, [name for name, _ in self.grid], self.space.names)

    def base_at(self, p):
        """The base scenario of grid point ``p`` (:attr:`base` for an ensemble).

        The last point's scenario is kept: the runs of a chunk are consecutive,
        so a sweep validates each point's scenario once per chunk, not per run.
        """
        if not self.grid:
            return self.base
        last = self.__dict__.get("_point_base")
        if last is None or last[0] != p:
            last = self.__dict__["_point_base"] = (p, scenario_mod.with_overrides(self.base, self.grid_values(p)))
        return last[1]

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


def chunk_peak_bytes(sc, runs):
    """Estimated peak memory of a sampled chunk of ``runs`` runs of ``sc``, beyond the worker's own.

    Runs x samples x state entries x :data:`CHUNK_BYTES_PER_STATE_SAMPLE`
    (a fit of measured peaks; the events a run adds, ~1 % of its samples in
    ``paper``, are within the fit).

    Parameters
    ----------
    sc : formation_model.Scenario
    runs : int

    Returns
    -------
    float
        Bytes.
    """
    samples = sc.duration / sc.params["t_s"] + 1
    return runs * samples * STATE_PER_FOLLOWER * max(1, sc.n_followers) * CHUNK_BYTES_PER_STATE_SAMPLE


def chunk_size_for(sc, semantics=None):
    """Runs per job (part of the spec, so of the store key).

    Sampled semantics: as many runs as fit in one vectorized batch with the
    worker below :data:`WORKER_MEMORY_BYTES` (:func:`chunk_peak_bytes` over
    :data:`WORKER_BASE_BYTES`), at most :data:`SAMPLED_CHUNK_RUNS`, at least
    one: shorter runs get chunks at least as large as longer ones. Continuous
    semantics: about :data:`CHUNK_SAMPLES` samples, at most :data:`MAX_CHUNK_RUNS`.
    """
    if (semantics or sc.semantics) == "sampled":
        fit = int((WORKER_MEMORY_BYTES - WORKER_BASE_BYTES) // chunk_peak_bytes(sc, 1))
        return max(1, min(SAMPLED_CHUNK_RUNS, fit))
    samples = sc.duration / sc.params["t_s"] * max(1, sc.n_followers) / 3
    return int(min(MAX_CHUNK_RUNS, max(1, math.ceil(CHUNK_SAMPLES / samples))))


def with_stored_chunk_size(spec, out):
    """``spec`` with the chunk size of the store in ``out`` when that store is of ``spec`` otherwise.

    Rows do not depend on the chunk size, but the chunk size is part of the
    spec and so of the store key: a campaign stored with another default
    chunk size (an older :func:`chunk_size_for`) is resumed in its own
    chunks rather than refused as another campaign's. A store that cannot be
    read, or of another spec, leaves ``spec`` as it is (the store then says why).

    Parameters
    ----------
    spec : CampaignSpec
    out : path-like
        The campaign's output folder.

    Returns
    -------
    CampaignSpec
    """
    try:
        stored = json.loads((Path(out) / STORE_DIR / SPEC_FILE).read_text(encoding="utf-8"))["spec"]
        size = stored["chunk_size"]
    except (OSError, ValueError, KeyError, TypeError):
        return spec
    if isinstance(size, bool) or not isinstance(size, int) or size < 1 or size == spec.chunk_size:
        return spec
    if jsonio.canonical_key({**stored, "chunk_size": spec.chunk_size}) != spec.key():
        return spec
    return dataclasses.replace(spec, chunk_size=size, parsed_space=spec.space)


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
    base, space = spec.base_at(p), spec.space
    rng = np.random.default_rng(np.random.SeedSequence(spec.seed, spawn_key=(k,)))
    seed = int(rng.integers(SEED_LIMIT)) if space.seed else int(base.seed)
    point = space.sample(rng) if point is None else np.asarray(point, float)
    sc = space.apply(base, point, seed=seed) if (space.dimension or space.seed) else base
    return RunRecord(k, seed, point, spec.grid_values(p) if spec.grid else {}, sc)


def reduce_trace(trace, schema=None):
    """Reduce a trace of the formation model to the verdict part of a row.

    Parameters
    ----------
    trace : hybrid.Trace
        From :func:`formation_model.simulate_scenario`.
    schema : campaigns.rows.RowSchema, optional
        The campaign's (:attr:`CampaignSpec.schema`); default: the schema of
        the trace's followers.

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
    schema = RowSchema.of(len(trace.agents)) if schema is None else schema
    sig = signals(trace)
    # solution_ok: not checked here (check_row sets it for the runs checked picks).
    checks = registry.evaluate_trace(trace, signals=sig)
    return monitor.row_of(trace, [(c.id, c.robot, c.holds, c.margin) for c in checks], sig["clearance"], schema)


def upgrade_rows(rows, schema):
    """Complete rows of a store written before ``solution_ok`` / ``BOUND_i_applied`` (in place).

    ``BOUND_i_applied`` is ``BOUND_i_holds is not None`` (what
    :func:`reduce_trace` writes) and ``solution_ok`` is ``None`` (not
    checked); rows that have them are left as they are.

    Parameters
    ----------
    rows : list of dict
    schema : campaigns.rows.RowSchema
        The campaign's (:attr:`CampaignSpec.schema`).

    Returns
    -------
    list of dict
        ``rows``.
    """
    pairs = [(schema.holds(b, i), schema.applied(b, i)) for i in range(schema.n_followers)
             for b in schema.bound_ids]
    for r in rows:
        for key in SOLUTION_COLUMNS:
            r.setdefault(key, None)
        for holds, applied in pairs:
            if holds in r:
                r.setdefault(applied, r[holds] is not None)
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
    return check_rows([trace])[0]


def check_rows(traces):
    """:func:`check_row` of each trace: sampled traces of one batch are checked
    together (``formation_model.verify_traces``), with the values of one by one.

    Parameters
    ----------
    traces : sequence of hybrid.Trace

    Returns
    -------
    list of dict
    """
    rows = []
    for check in verify_traces(traces, factor=CHECK_FACTOR):
        counts = " ".join(f"{k}:{n}" for k, n in check.counts.items() if n)
        rows.append({"solution_ok": bool(check.ok), "solution_residual": float(check.worst_residual),
                     "solution_violations": counts})
    return rows


def run_chunk(spec, start, stop, points=None, extra=None):
    """Simulate runs ``start .. stop-1`` of a campaign and reduce each to a row.

    The one function through which campaigns simulate (a Dask task, or a
    call in-process with ``--workers 1``). Sampled runs go through
    :func:`formation_model.simulate_batch` (one vectorized pass for the
    chunk, each trace bit-identical to the run alone), each trace reduced
    by a :class:`campaigns.monitor.ChunkReducer` as it is built; continuous runs one
    after the other, each reduced by :func:`reduce_trace`.

    Parameters
    ----------
    spec : CampaignSpec
        With its parsed space and schema (pickled with it to a worker).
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
        One row per run (``spec.schema.columns``). ``wall_time_s`` is the run's
        share of the chunk's simulation and reduction time [s] (the chunk's
        time divided by its runs for a batch), the only entry that is not
        reproducible.
    """
    schema = spec.schema
    given = [None] * (stop - start) if points is None else np.asarray(points, float).reshape(stop - start, -1)
    records = [scenario_of_run(spec, k, point) for k, point in zip(range(start, stop), given)]
    t0 = time.perf_counter()
    check = {r.run: checked(spec, r.run) for r in records}

    def reduce(trace, run):
        row = reduce_trace(trace, schema)
        if extra is not None:
            row.update(extra(trace))
        if check[run]:
            row.update(check_row(trace))
        return row
    if spec.semantics == "sampled":
        # Each trace of the batch is reduced (campaigns.monitor: the rows of reduce_trace value for
        # value) as soon as it is built, then dropped, but for the few picked for the check: the
        # chunk holds the batch's buffers and those traces, not all its traces; the picked ones
        # are checked together (check_rows), issue 19.
        reduce_run = monitor.ChunkReducer(schema)
        pending = iter(records)     # simulate_batch reduces in batch order
        picked = []

        def reduce_sampled(trace, scenario):
            rec = next(pending)
            row = reduce_run(trace)
            if extra is not None:
                row.update(extra(trace))
            if check[rec.run]:
                picked.append((row, trace))
            return row
        verdicts = simulate_batch([r.scenario for r in records], reduce=reduce_sampled, chunk_size=len(records))
        for (row, _), columns in zip(picked, check_rows([trace for _, trace in picked])):
            row.update(columns)
        del picked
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
        row.update({name: float(v) for name, v in zip(schema.space, rec.point)})
        row.update(verdict)
        row["wall_time_s"] = wall
        rows.append(row)
    return rows
