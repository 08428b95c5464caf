"""Ensembles: how often every verdict holds over perturbed runs of a scenario.

>>> from formation_model import scenario
>>> from campaigns.ensemble import run_ensemble
>>> base = scenario.load("paper", overrides={"duration": 5.0})
>>> summary = run_ensemble(base, runs=8, perturb=["seed", "poses=0.1"], workers=1,
...                        out="out/ens", progress=False)          # doctest: +SKIP
>>> [(v["id"], v["robot"], v["holds"], v["applicable"], v["fraction"], v["ci"])
...  for v in summary["verdicts"]]                                  # doctest: +SKIP

Outputs in ``out``: ``campaign.json`` (spec, store key, provenance),
``runs.csv``, ``summary.json``, ``report.html`` / ``report.md`` /
``figures/``, and the chunk store ``store/`` (:mod:`campaigns.store`).

References
----------
docs/design.md §11; issue 12 (machine-readable contract).
"""

from __future__ import annotations

import csv
import io
import math
import shutil
import time
from pathlib import Path

from hybrid import jsonio
from hybrid.atomic import atomic_write_text
from hybrid.provenance import provenance
from formation_model import scenario as scenario_mod

from . import stats
from .execute import check_campaign_size, chunks_of, execute
from .jobs import CHECK_FACTOR, CHECK_RATE, CampaignSpec, chunk_size_for, upgrade_rows, with_stored_chunk_size
from .space import SpaceError, parse_space
from .store import Store

#: The outputs of an ensemble beside its store, campaign.json first: removed before new ones
#: are written (it is written last, once the others are complete).
OUTPUTS = ("campaign.json", "runs.csv", "summary.json", "report.html", "report.md", "figures")

__all__ = ["run_ensemble", "ensemble_spec", "check_rate_of", "solution_check_summary", "check_ensemble_args",
           "write_runs_csv", "csv_value"]


def check_ensemble_args(runs, confidence, half_width, workers):
    """Refuse bad numbers before any work (field, value, rule)."""
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise SpaceError("--runs", runs, "must be an integer >= 1")
    if not 0 < confidence < 1:
        raise SpaceError("--confidence", confidence, "must satisfy 0 < confidence < 1")
    if half_width is not None and not 0 < half_width <= 0.5:
        raise SpaceError("--half-width", half_width, "must satisfy 0 < H <= 0.5")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise SpaceError("--workers", workers, "must be an integer >= 1")


def check_rate_of(check_rate, semantics):
    """The fraction of runs to check (``--check-rate``; default :data:`campaigns.jobs.CHECK_RATE`)."""
    if check_rate is None:
        return CHECK_RATE[semantics]
    if isinstance(check_rate, bool) or not isinstance(check_rate, (int, float)) or not 0 <= check_rate <= 1:
        raise SpaceError("--check-rate", check_rate, "must be a number in [0, 1]")
    return float(check_rate)


def seed_and_semantics(base, seed, semantics):
    """A campaign's seed (``--seed``, an integer >= 0) and semantics
    (``--semantics``, default the scenario's), validated: ``(seed, semantics)``."""
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SpaceError("--seed", seed, "must be an integer >= 0")
    sem = semantics or base.semantics
    if sem not in ("sampled", "continuous"):
        raise SpaceError("--semantics", sem, "must be 'sampled' or 'continuous'")
    return int(seed), sem


def ensemble_spec(base, *, semantics=None, perturb=(), seed=0, check_rate=None, chunk_size=None):
    """The :class:`campaigns.jobs.CampaignSpec` of an ensemble (perturbations validated).

    ``chunk_size`` (runs per job, an integer >= 1) defaults to
    :func:`campaigns.jobs.chunk_size_for`; rows do not depend on it, the store key does.
    """
    seed, sem = seed_and_semantics(base, seed, semantics)
    rate = check_rate_of(check_rate, sem)
    if chunk_size is None:
        chunk_size = chunk_size_for(base, sem)
    elif isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
        raise SpaceError("chunk_size", chunk_size, "must be an integer >= 1")
    space = parse_space(perturb, base)
    return CampaignSpec("ensemble", scenario_mod.to_raw(base), sem, space.specs, int(seed),
                        chunk_size, check_rate=rate, parsed_space=space)


def csv_value(v):
    """One ``runs.csv`` / ``grid.csv`` cell: empty for None, ``true``/``false``, exact floats."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    return str(v)


def write_runs_csv(path, schema, rows):
    """Write rows as ``runs.csv`` (atomically): the header is ``schema.columns``
    (:class:`campaigns.rows.RowSchema`), a missing entry an empty cell."""
    columns = schema.columns
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([csv_value(r.get(c)) for c in columns])
    atomic_write_text(path, buf.getvalue())


def _campaign_doc(spec, store, extra):
    return {"kind": spec.kind, "store_key": store.key, "spec": spec.to_dict(), **extra,
            "provenance": provenance()}


def solution_check_summary(spec, rows):
    """``summary.json``'s ``solution_check``: rate, bound, and what the checked runs gave."""
    done = [r for r in rows if r.get("solution_ok") is not None]
    residuals = [r["solution_residual"] for r in done if r.get("solution_residual") is not None]
    return {"rate": spec.check_rate, "factor": CHECK_FACTOR if spec.semantics == "continuous" else None,
            "checked": len(done), "checked_runs": [r["run"] for r in done],
            "failed": stats.solution_failed(rows),
            "worst_residual": max(residuals) if residuals else None,
            "rule": ("a random subset of runs (each run independently with probability rate, from the "
                     "campaign seed) is checked by formation_model.verify_trace (hybrid.check_solution): "
                     "segments re-integrated, sides, guards, resets and zero-order-hold steps; a run that "
                     "fails is left out of every verdict")}


def run_ensemble(base, *, runs, out, semantics=None, perturb=(), seed=0, confidence=0.95, half_width=None,
                 workers=None, scheduler=None, force=False, progress=True, check_rate=None, yes=False,
                 chunk_size=None):
    """Run (or resume) an ensemble and write its outputs.

    Parameters
    ----------
    base : formation_model.Scenario
    runs : int
        Number of runs (the maximum with ``half_width``).
    out : path-like
        Output folder (store and outputs).
    semantics : str, optional
        Default: the scenario's.
    perturb : sequence of str
        :mod:`campaigns.space` specs; empty means ``["seed"]``.
    seed : int
        Campaign seed.
    confidence : float
        Confidence of the two-sided Clopper-Pearson intervals.
    half_width : float, optional
        Sequential stop once every interval is narrower than ``2 half_width``
        (rule in :mod:`campaigns.stats`; not-evaluable verdicts do not hold
        it back).
    workers, scheduler
        See :func:`campaigns.execute.execute`.
    force : bool
        Discard another spec's store in ``out``.
    progress : bool
    check_rate : float, optional
        Fraction of runs checked to be solutions of the model
        (:func:`campaigns.jobs.checked`); default
        :data:`campaigns.jobs.CHECK_RATE` of the semantics.
    yes : bool
        Allow more than :data:`campaigns.execute.MAX_CAMPAIGN_RUNS` runs.
    chunk_size : int, optional
        Runs per job. Default: the chunk size of this spec's store in
        ``out`` if there is one (a campaign stored with an older default is
        resumed, not refused), else :func:`campaigns.jobs.chunk_size_for`.
        Rows do not depend on it.

    Returns
    -------
    dict
        The ``summary.json`` document: ``solution_check``
        (:func:`solution_check_summary`), ``runs`` (in the ensemble),
        ``runs_counted`` (those the verdicts count), ``solution_failed`` (run
        indices left out: ``solution_ok`` false) and
        ``solution_failed_count``, ``confidence``, ``verdicts`` (``id``,
        ``robot``, ``holds``, ``applicable``, ``runs``, ``fraction`` =
        holds / applicable, ``ci``, ``evaluable``, ``worst_margin``,
        ``worst_run``, ``quantiles``; :class:`campaigns.stats.Verdict`:
        ``fraction`` and ``ci`` null when not evaluable), ``stopping``,
        ``hoeffding_runs``, ``wall_time_s``, ``runs_per_s``,
        ``provenance``.

    Raises
    ------
    formation_model.ScenarioError, campaigns.store.StoreError
        Bad input or unusable output folder, before any run.
    """
    check_ensemble_args(runs, confidence, half_width, workers)
    spec = ensemble_spec(base, semantics=semantics, perturb=perturb, seed=seed, check_rate=check_rate,
                         chunk_size=chunk_size)
    if chunk_size is None:
        spec = with_stored_chunk_size(spec, out)
    check_campaign_size("--runs", runs, base, spec.semantics, yes)
    store = Store(out, spec, force=force)
    out = Path(out)
    args = {"runs": runs, "confidence": confidence, "half_width": half_width}
    # Nothing is written before the first chunk result (the store opens then) and campaign.json
    # comes last, with the outputs: an unreachable scheduler or a kill leaves no half campaign.
    t0 = time.perf_counter()
    computed = 0
    if half_width is None:
        sizes, level = [runs], confidence
    else:
        sizes = stats.look_schedule(runs)
        level = 1.0 - (1.0 - confidence) / len(sizes)
    stopped_early = False
    for n in sizes:
        # The chunks of the whole campaign holding runs 0 .. n-1 (one layout for every look and
        # every --half-width, so a store serves them all); a look counts its n runs only
        # (campaigns.stats.look_schedule), the rest of its last chunk waits for the next look.
        chunks = chunks_of(min(runs, math.ceil(n / spec.chunk_size) * spec.chunk_size), spec.chunk_size)
        computed += sum(b - a for a, b in chunks if not store.done(a, b))
        execute(spec, chunks, store, workers=workers, scheduler=scheduler, progress=progress)
        rows = upgrade_rows(store.read(chunks)[:n], spec.schema)
        verdicts = stats.verdicts_of(rows, spec.schema, level)
        if half_width is not None and stats.narrow_enough(verdicts, half_width):
            stopped_early = n < runs
            break
    wall = time.perf_counter() - t0
    failed = stats.solution_failed(rows)
    if half_width is None:
        rule = {"rule": "fixed", "text": f"{runs} runs, no sequential stopping", "stopped_early": False,
                "looks": [runs]}
    else:
        rule = {"rule": "bonferroni_looks",
                "text": (f"intervals examined only at the ensemble sizes {sizes}; at each look every "
                         f"Clopper-Pearson interval is computed at confidence 1 - alpha/{len(sizes)} = "
                         f"{level:.6g} (Bonferroni over the {len(sizes)} looks), and the campaign stops at "
                         f"the first look where all are narrower than 2H = {2 * half_width:g} (verdicts "
                         "not evaluable at that look, applying in none of its runs, have no interval and are "
                         "not waited for). The intervals "
                         f"reported are those of the stopping look; by the union bound each covers its "
                         f"fraction with probability >= {confidence:g} despite the repeated looks (no "
                         "correction across the different verdicts)."),
                "half_width": half_width, "looks": sizes, "look_confidence": level,
                "stopped_early": stopped_early,
                "not_evaluable": [[v.id, v.robot] for v in verdicts if not v.evaluable]}
    summary = {
        "kind": "ensemble", "scenario": base.name, "semantics": spec.semantics, "perturb": list(spec.perturb),
        "seed": spec.seed, "runs": len(rows), "runs_requested": runs,
        "runs_counted": len(rows) - len(failed), "solution_failed": failed, "solution_failed_count": len(failed),
        "confidence": confidence,
        "interval_confidence": level, "interval": "Clopper-Pearson (exact, two-sided)",
        "verdicts": [v.to_dict() for v in verdicts],
        "solution_check": solution_check_summary(spec, rows),
        "stopping": rule,
        "hoeffding_runs": stats.hoeffding_runs(half_width if half_width else 0.05, confidence),
        "hoeffding_half_width": half_width if half_width else 0.05,
        "wall_time_s": wall, "runs_computed": computed,
        "runs_per_s": computed / wall if computed and wall > 0 else None,
        "chunk_size": spec.chunk_size, "store_key": store.key,
        "provenance": provenance(),
    }
    store.open()  # every chunk was stored already: the store is this spec's, nothing to replace
    # The outputs of the previous invocation (another --runs of the same spec) go before any of
    # this one is written: a kill in between leaves this campaign's outputs or none, never a mix.
    for name in OUTPUTS:
        _remove(out / name)
    write_runs_csv(out / "runs.csv", spec.schema, rows)
    atomic_write_text(out / "summary.json", jsonio.dumps(summary) + "\n")
    from .report import write_ensemble_report

    write_ensemble_report(out, summary, rows, spec.schema)
    # Last: a campaign.json says the outputs beside it are complete and of this spec.
    atomic_write_text(out / "campaign.json", jsonio.dumps(_campaign_doc(spec, store, args)) + "\n")
    return summary


def _remove(path):
    """Remove an output file or folder if it is there."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)
