"""Sweeps: admissibility (and, with runs, behaviour) over a parameter grid.

Every admissibility condition of :mod:`proofs.conditions` is evaluated over
the whole grid at once by its vectorized numeric twin
(:func:`proofs.check.margins_grid`, no simulation): a 200 x 200 grid takes a
few tens of milliseconds. With ``runs_per_point = R`` every grid point also
gets an ensemble of ``R`` runs (disturbance seed drawn per run), giving the
fraction of runs where each verdict holds.

``grid.csv``: one column per grid name, then ``admissible``, ``n_failed``,
``first_failed`` (the first failing condition in ``proofs``' order, empty
when admissible), ``min_margin`` (over all conditions),
``min_dependent_margin`` (over the conditions that depend on the swept names,
:func:`condition_dependence`; empty when none does), one ``margin_ID`` column
per condition id (``margin_lambda_gt_tca_vmax[0]``, ``margin_bracket_neg[M=4]``),
then with runs one ``fraction_ID_ROBOT`` column per verdict.

A condition that does not depend on the swept names has one margin over the
whole grid; ``summary.json`` lists those under ``independent_conditions``
(id, equation, margin, holds) and the others under ``dependent_conditions``,
and the report draws only the dependent ones on the map.

References
----------
Guerra et al. 2015, sections 2-3 (conditions, via :mod:`proofs`).
"""

from __future__ import annotations

import csv
import io
import math
import time
from pathlib import Path

import numpy as np

from hybrid import jsonio
from hybrid.atomic import atomic_write_text
from hybrid.provenance import provenance
from proofs import bounds as pbounds
from proofs import conditions as pconditions
from proofs.check import margins_grid
from proofs.params import validate_variants
from proofs.symbols import FOLLOWER as P_FOLLOWER
from proofs.symbols import SCALAR as P_SCALAR
from formation_model import scenario as scenario_mod
from formation_model.scenario import FOLLOWER_PARAMS, SCALAR_PARAMS

from . import stats
from .ensemble import csv_value, write_runs_csv
from .execute import MAX_SWEEP_POINTS, MAX_SWEEP_RUNS, check_campaign_size, chunks_of, execute
from .jobs import CHECK_RATE, CampaignSpec, chunk_size_for, with_stored_chunk_size
from .space import FIXED_GRID, FIXED_GRID_RULE, SpaceError, check_parameter_value, parse_range
from .store import Store

__all__ = ["parse_grid", "parse_grid_specs", "admissibility_grid", "condition_dependence", "run_sweep", "MAX_POINTS",
           "MAX_RUNS", "DEPENDENCE_RULE"]

#: Grid points and simulated runs allowed without ``--yes`` (defined with the
#: other campaign limits in :mod:`campaigns.execute`, which the command line
#: reads without loading this module's proofs).
MAX_POINTS, MAX_RUNS = MAX_SWEEP_POINTS, MAX_SWEEP_RUNS
#: Bytes per grid point while a sweep is built: ~60 margin columns of float64,
#: their text in grid.csv (~800 bytes per row measured at 10**5 points).
GRID_BYTES_PER_POINT = 1_500


def parse_grid_specs(texts, base):
    """Parse ``NAME=START:STOP:COUNT`` grid specs without building any value.

    Returns
    -------
    list of (str, float, float, int)
        Name, start, stop and count of every axis: the grid's size is known
        (``math.prod`` of the counts) before anything is allocated.

    Raises
    ------
    SpaceError
        As :func:`parse_grid`.
    """
    if not texts:
        raise SpaceError("--grid", None, "at least one NAME=START:STOP:COUNT is needed")
    out = []
    for text in texts:
        name, sep, value = str(text).partition("=")
        name = name.strip()
        if sep and name in FIXED_GRID:
            raise SpaceError(name, value, FIXED_GRID_RULE)
        if not sep or name not in SCALAR_PARAMS + FOLLOWER_PARAMS:
            raise SpaceError(name or "--grid", text, "must be NAME=START:STOP:COUNT with NAME one of "
                             + ", ".join(n for n in SCALAR_PARAMS + FOLLOWER_PARAMS if n not in FIXED_GRID))
        if name in [n for n, *_ in out]:
            raise SpaceError(name, text, "given twice")
        start, stop, count = parse_range(name, value, count=3)
        if count != int(count) or count < 1:
            raise SpaceError(name, value, "COUNT must be an integer >= 1")
        for end in (start, stop):
            check_parameter_value(base, name, end)
        out.append((name, start, stop, int(count)))
    return out


def parse_grid(texts, base):
    """Parse ``NAME=START:STOP:COUNT`` grid specs.

    Parameters
    ----------
    texts : sequence of str
    base : formation_model.Scenario
        For the parameter domains (both ends are validated like a scenario).

    Returns
    -------
    list of (str, ndarray)
        Names and values (``numpy.linspace(START, STOP, COUNT)``).

    Raises
    ------
    SpaceError
        Unknown name, repeated name, malformed range, COUNT < 1, an end
        outside the parameter's domain, a name of
        :data:`campaigns.space.FIXED_GRID`.
    """
    return [(name, np.linspace(start, stop, count)) for name, start, stop, count in parse_grid_specs(texts, base)]


def admissibility_grid(base, grid):
    """Margins of every admissibility condition over a grid.

    Parameters
    ----------
    base : formation_model.Scenario
    grid : list of (str, ndarray)

    Returns
    -------
    (dict of str to ndarray, ndarray of bool, ndarray of str, ndarray of int, ndarray)
        Condition id (``id[i]`` per follower) -> margin of shape
        ``(len(v1), len(v2), ...)``; admissible; first failing condition id
        (``""`` where admissible); number of failing conditions; smallest
        margin. A condition holds where its margin is ``>= 0`` (``> 0`` for
        strict ones), the rule of :mod:`proofs.conditions`; ``nan`` (undefined)
        fails.
    """
    margins = margins_grid(base.params, base.variants, {n: v for n, v in grid})
    specs = pconditions.specs(validate_variants(base.variants), base.n_followers,
                              len(base.obstacles))
    strict = {s.id: s.strict for s in specs}
    shape = tuple(len(v) for _, v in grid)
    fails = []
    for cid, m in margins.items():
        m = np.asarray(m, float)
        with np.errstate(invalid="ignore"):
            # Per-follower margins are named "ID[i]"; the bracket specs carry "[M=m]" in their own id.
            ok = m > 0 if strict[cid if cid in strict else cid.rsplit("[", 1)[0]] else m >= 0
        fails.append(~ok)
    fails = np.array(fails).reshape(len(margins), *shape)
    ids = np.array(list(margins), dtype=object)
    n_failed = fails.sum(axis=0)
    first = np.where(n_failed > 0, ids[np.argmax(fails, axis=0)], "")
    stack = np.array([np.asarray(m, float) for m in margins.values()]).reshape(len(margins), *shape)
    min_margin = np.min(np.where(np.isnan(stack), -np.inf, stack), axis=0)
    return margins, n_failed == 0, first, n_failed, min_margin


#: How :func:`condition_dependence` decides (written into ``summary.json``).
DEPENDENCE_RULE = ("a condition depends on the swept names when its sympy margin in proofs.conditions reads one "
                   "of them (derived quantities expanded: t_ca = (1 - k) pi / rho_2 is substituted in the "
                   "conditions, Delta_i stands for delta_i + v_L_max T_f_bar(K_f, rho_f) unless the scenario "
                   "sets Delta) or when its margin is not the same number at every grid point")


def _spec_of(base):
    """Margin id (``ID[i]`` per follower) -> its :class:`proofs.conditions.ConditionSpec`."""
    specs = pconditions.specs(validate_variants(base.variants), base.n_followers, len(base.obstacles))
    out = {}
    for spec in specs:
        for cid in ([f"{spec.id}[{i}]" for i in range(base.n_followers)] if spec.per_follower else [spec.id]):
            out[cid] = spec
    return out


def _parameters_read(spec, base):
    """Parameter keys a condition's margin reads, with the derived ``Delta_i`` expanded."""
    key_of = {sym: key for key, sym in {**P_SCALAR, **P_FOLLOWER}.items()}
    keys = set()
    for sym in spec.margin.free_symbols:
        if sym not in key_of:
            continue
        keys.add(key_of[sym])
        if key_of[sym] == "Delta" and "Delta" not in base.params:
            # proofs.conditions.namespace fills Delta in as bounds.Delta (after eq. 12).
            keys |= {key_of[s] for s in pbounds.Delta.expr.free_symbols if s in key_of}
    return keys


def condition_dependence(base, names, margins):
    """Which conditions depend on the swept names.

    Rule (:data:`DEPENDENCE_RULE`): a condition depends on the swept names
    when the free symbols of its sympy margin (:mod:`proofs.conditions`,
    where ``t_ca`` is already substituted; ``Delta_i`` expanded to
    ``delta_i + v_L_max T_f_bar(K_f, rho_f)`` when the scenario does not set
    ``Delta``) include one of them, **or** when its computed margin is not the
    same number (``nan`` included) at every grid point. The numeric half
    catches any path the symbols miss; a symbolic dependence whose margin
    happens to be constant over this grid stays a dependence.

    Parameters
    ----------
    base : formation_model.Scenario
    names : sequence of str
        The swept names (names ``proofs`` does not read reach no condition).
    margins : dict of str to ndarray
        Margin id -> margin over the grid (:func:`admissibility_grid`).

    Returns
    -------
    dict of str to dict
        Margin id -> ``{"parameters": sorted swept names its margin reads,
        "symbolic": bool, "varies": bool, "dependent": bool}``, in the order
        of ``margins``.
    """
    specs = _spec_of(base)
    swept = set(names)
    out = {}
    for cid, m in margins.items():
        reads = sorted(_parameters_read(specs[cid], base) & swept)
        m = np.asarray(m, float).ravel()
        varies = bool(m.size) and not np.array_equal(m, np.full_like(m, m[0]), equal_nan=True)
        out[cid] = {"parameters": reads, "symbolic": bool(reads), "varies": varies,
                    "dependent": bool(reads) or varies}
    return out


def _write_grid_csv(path, columns, values, points, block=10_000):
    """``grid.csv`` from column arrays, formatted like ``runs.csv`` (:func:`campaigns.ensemble.csv_value`)."""
    def cells(v):
        if isinstance(v, np.ndarray) and v.dtype.kind == "f":
            # csv_value's text of a float (repr; inf, -inf, nan), without a call per cell.
            out = list(map(repr, v.tolist()))
            for i in np.flatnonzero(~np.isfinite(v)):
                out[i] = "nan" if np.isnan(v[i]) else "inf" if v[i] > 0 else "-inf"
            return out
        return [csv_value(x) for x in (v.tolist() if isinstance(v, np.ndarray) else v)]

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for start in range(0, points, block):
        w.writerows(zip(*(cells(values[c][start:start + block]) for c in columns)))
    atomic_write_text(path, buf.getvalue())


def _holds(spec, margin):
    return bool(margin > 0) if spec.strict else bool(margin >= 0)


def run_sweep(base, grid_texts, *, out, runs=0, yes=False, semantics=None, seed=0, confidence=0.95,
              workers=None, scheduler=None, force=False, progress=True):
    """Sweep a scenario over a grid and write ``grid.csv``, ``summary.json`` and the report.

    Parameters
    ----------
    base : formation_model.Scenario
    grid_texts : sequence of str
        ``NAME=START:STOP:COUNT``.
    out : path-like
    runs : int
        Runs per grid point (0: admissibility only).
    yes : bool
        Allow grids above :data:`MAX_POINTS` points or :data:`MAX_RUNS` runs.
    semantics, seed, confidence, workers, scheduler, force, progress
        As :func:`campaigns.ensemble.run_ensemble`.

    Returns
    -------
    dict
        ``summary.json``: ``points``, ``admissible_points``, ``grid``,
        ``runs_per_point``, ``dependence_rule``, ``dependent_conditions``
        (margin ids, :func:`condition_dependence`), ``independent_conditions``
        (``{"id", "equation", "meaning", "margin", "holds"}`` each, the margin
        being the same at every point), ``wall_time_s``, ``provenance``.
    """
    axes = parse_grid_specs(grid_texts, base)
    # Counted before anything is built: chi=0:0.1:1e9 took 8 GB before its refusal.
    points = math.prod(count for *_, count in axes)
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 0:
        raise SpaceError("--runs", runs, "must be an integer >= 0")
    if points > MAX_POINTS and not yes:
        raise SpaceError("--grid", points, f"more than {MAX_POINTS} grid points need --yes (about "
                         f"{points * GRID_BYTES_PER_POINT / 1e9:.3g} GB of margins and grid.csv)")
    if points * runs > MAX_RUNS and not yes:
        raise SpaceError("--runs", runs, f"{points} points x {runs} runs = {points * runs} simulations; "
                         f"more than {MAX_RUNS} need --yes")
    if runs:
        check_campaign_size("--runs", points * runs, base, semantics or base.semantics, yes)
    grid = [(name, np.linspace(start, stop, count)) for name, start, stop, count in axes]
    out = Path(out)
    t0 = time.perf_counter()
    margins, admissible, first, n_failed, min_margin = admissibility_grid(base, grid)
    t_margins = time.perf_counter() - t0
    names = [n for n, _ in grid]
    dependence = condition_dependence(base, names, margins)
    dependent = [cid for cid, d in dependence.items() if d["dependent"]]
    specs = _spec_of(base)
    independent = [{"id": cid, "equation": specs[cid].equation, "meaning": specs[cid].meaning,
                    "margin": float(np.asarray(margins[cid], float).flat[0]),
                    "holds": _holds(specs[cid], np.asarray(margins[cid], float).flat[0])}
                   for cid, d in dependence.items() if not d["dependent"]]
    flat = {cid: np.asarray(m, float).ravel() for cid, m in margins.items()}
    if dependent:
        min_dep = np.min([np.where(np.isnan(flat[c]), -np.inf, flat[c]) for c in dependent], axis=0)
    mesh = np.meshgrid(*(v for _, v in grid), indexing="ij")
    # Column arrays, written by blocks (:func:`_write_grid_csv`): ~60 columns x 10**5 points as row
    # dicts took over a gigabyte.
    values = {**{n: m.ravel() for n, m in zip(names, mesh)}, "admissible": admissible.ravel(),
              "n_failed": n_failed.ravel(), "first_failed": first.ravel(), "min_margin": min_margin.ravel(),
              "min_dependent_margin": min_dep if dependent else [None] * points,
              **{f"margin_{cid}": m for cid, m in flat.items()}}
    columns = list(values)
    fractions = None
    sem = semantics or base.semantics
    spec = CampaignSpec("sweep", scenario_mod.to_raw(base), sem, ("seed",), int(seed), chunk_size_for(base, sem),
                        tuple((n, tuple(float(x) for x in v)) for n, v in grid), max(runs, 1),
                        check_rate=CHECK_RATE.get(sem, 0.0) if runs else 0.0)
    # a sweep stored with an older default chunk size resumes in its chunks
    spec = with_stored_chunk_size(spec, out)
    store = Store(out, spec, force=force)
    if runs:
        # Every grid point's scenario must be valid before any run starts.
        for p in range(points):
            scenario_mod.with_overrides(base, spec.grid_values(p))
        # Run k is replicate k % runs of grid point k // runs; a chunk may span points (one batch).
        chunks = chunks_of(points * runs, spec.chunk_size)
        execute(spec, chunks, store, workers=workers, scheduler=scheduler, progress=progress)
        run_rows = store.read(chunks)
        write_runs_csv(out / "runs.csv", spec.schema, run_rows)
        fractions = {}
        for p in range(points):
            vs = stats.verdicts_of(run_rows[p * runs:(p + 1) * runs], spec.schema, confidence)
            for v in vs:
                col = f"fraction_{v.id}" + (f"_{v.robot}" if v.robot else "")
                # A verdict that applied in none of the point's runs has no fraction: empty cell, nan on the map.
                values.setdefault(col, [None] * points)[p] = v.fraction
                fractions.setdefault(col, np.full(points, np.nan))[p] = np.nan if v.fraction is None else v.fraction
        columns += list(fractions)
        shape = admissible.shape
        fractions = {k: f.reshape(shape) for k, f in fractions.items()}
    store.open()  # the store is lazy (campaigns.store): a sweep without runs must still claim its folder
    _write_grid_csv(out / "grid.csv", columns, values, points)
    summary = {"kind": "sweep", "scenario": base.name, "grid": [[n, v.tolist()] for n, v in grid],
               "points": points, "admissible_points": int(admissible.sum()), "runs_per_point": runs,
               "dependence_rule": DEPENDENCE_RULE, "dependent_conditions": dependent,
               "independent_conditions": independent,
               "margins_time_s": t_margins, "wall_time_s": time.perf_counter() - t0,
               "store_key": store.key, "provenance": provenance()}
    atomic_write_text(out / "campaign.json", jsonio.dumps({"kind": "sweep", "store_key": store.key,
                                                           "spec": spec.to_dict(), "provenance": provenance()})
                      + "\n")
    atomic_write_text(out / "summary.json", jsonio.dumps(summary) + "\n")
    from .report import write_sweep_report

    if len(grid) <= 2:
        write_sweep_report(out, summary, names, [v for _, v in grid],
                           {k: np.asarray(m, float) for k, m in margins.items()}, first, fractions)
    return summary
