"""Which uncertainty drives a bound: Sobol indices of every bound's robustness and of the switch counts.

For an output ``Y = f(X)`` of independent inputs grouped into ``G`` groups
``X_A``, the first-order index ``S_A = Var(E[Y | X_A]) / Var(Y)`` is the
share of the variance that ``X_A`` explains alone, and the total index
``S_TA = E[Var(Y | X_~A)] / Var(Y)`` the share it takes part in,
interactions included (``S_A <= S_TA``; an additive ``f`` has ``S_A =
S_TA``). Both are estimated from Saltelli's design (SALib: a scrambled Sobol'
sequence of ``N`` base points and ``N G`` radial ones, ``N (G + 2)`` runs),
with Jansen's and Saltelli's estimators and bootstrap confidence intervals.

The groups of a perturbation space (:mod:`campaigns.space`): ``poses_i`` (the
``dx_i, dy_i`` of follower ``i``), ``headings`` (every ``dtheta_i``),
``disturbance`` (every held value of ``disturbance=K``), and each
``NAME=LO:HI`` alone. The outputs, per follower ``i``: every bound's margin
(:mod:`reports.registry`, where it applied in every run; a bound that applies
in some runs only has no value to decompose and is reported as such) and
``switches_i``. Runs go through :class:`campaigns.points.PointRunner`
(batched, stored, resumable, on Dask). Contract: docs/rare-events.md.

References
----------
A. Saltelli et al., "Variance based sensitivity analysis of model output",
Computer Physics Communications 181 (2010); J. Herman, W. Usher, "SALib",
JOSS 2017.
"""

from __future__ import annotations

import math
import shutil
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from formation_model import scenario as scenario_mod
from hybrid import jsonio
from hybrid.atomic import atomic_write_text
from hybrid.provenance import provenance

from . import stats
from .execute import check_campaign_size
from .jobs import CampaignSpec, chunk_size_for
from .rare import MissingLibrary, limit_state_space
from .space import SpaceError
from .store import KeyedSpec

__all__ = ["SensitivitySpec", "groups_of", "base_samples", "sobol_indices", "run_sensitivity", "need_salib",
           "MIN_BASE_SAMPLES", "RESAMPLES"]

#: Fewest base points ``N`` of Saltelli's design: with fewer, a bootstrap interval of an index spans
#: most of [0, 1] (the linear test function of tests/campaigns/test_sensitivity.py: half-widths
#: ~0.3 at N = 8, ~0.15 at 32).
MIN_BASE_SAMPLES = 16
#: Relative spread below which an output is one constant (a parameter-level bound: the same
#: value up to the last bits of the arithmetic in every run), not decomposed.
CONSTANT_RTOL = 1e-12
#: Bootstrap resamples of every interval (SALib's default).
RESAMPLES = 100
#: Outputs beside the store.
OUTPUTS = ("campaign.json", "runs.csv", "summary.json", "report.html", "report.md", "figures")
#: Version of the spec layout (part of the store key).
SPEC_VERSION = 1


def need_salib():
    """Import SALib's Sobol' sampler and analyser, or raise :class:`MissingLibrary` naming the extra."""
    try:
        from SALib.analyze import sobol as analyze
        from SALib.sample import sobol as sample
    except ImportError:
        raise MissingLibrary("sensitivity", "SALib", "needs SALib: pip install 'formation-hybrid[rare]'") from None
    return sample, analyze


def groups_of(space):
    """The Sobol group of every coordinate of a space (module docstring), in coordinate order."""
    out = []
    for d in space.dims:
        if d.kind == "poses":
            out.append(f"poses_{d.index[0]}")
        elif d.kind in ("headings", "disturbance"):
            out.append(d.kind)
        else:
            out.append(d.name)
    return out


def base_samples(runs, n_groups):
    """``N`` of Saltelli's design within ``runs`` runs: the largest power of 2 with ``N (G + 2) <= runs``.

    Raises
    ------
    SpaceError
        ``runs`` below ``MIN_BASE_SAMPLES (G + 2)``, naming that minimum.
    """
    per = n_groups + 2
    minimum = MIN_BASE_SAMPLES * per
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < minimum:
        raise SpaceError("--runs", runs, f"too small for {n_groups} Sobol groups: Saltelli's design takes N (G + 2) "
                         f"runs with N >= {MIN_BASE_SAMPLES}, at least {minimum}")
    return 2 ** int(math.floor(math.log2(runs // per)))


def sobol_indices(problem, Y, *, confidence=0.95, seed=0, resamples=RESAMPLES):
    """First-order and total indices of ``Y`` over the groups of ``problem`` (SALib).

    Parameters
    ----------
    problem : dict
        SALib problem (``num_vars``, ``names``, ``bounds``, ``groups``).
    Y : array_like, shape (N (G + 2),)
        Outputs at the points of ``SALib.sample.sobol.sample(problem, N,
        calc_second_order=False)``.

    Returns
    -------
    dict
        ``groups``; ``S1``, ``S1_conf``, ``ST``, ``ST_conf`` (lists over the
        groups; ``conf`` the half-width of the bootstrap interval at
        ``confidence``), ``variance`` of ``Y``.
    """
    _, analyze = need_salib()
    Y = np.asarray(Y, float)
    with warnings.catch_warnings():
        # SALib warns when a bootstrap resample is constant (a switch count); the interval says it.
        # Its bootstrap ignores a seed of 0 (``if seed:``) and draws from the global state: seed + 1.
        warnings.simplefilter("ignore", UserWarning)
        res = analyze.analyze(problem, Y, calc_second_order=False, num_resamples=resamples,
                              conf_level=confidence, print_to_console=False, seed=seed + 1)
    groups = list(dict.fromkeys(problem.get("groups") or problem["names"]))
    return {"groups": groups, **{k: [float(v) for v in res[k]] for k in ("S1", "S1_conf", "ST", "ST_conf")},
            "variance": float(np.var(Y))}


@dataclass(frozen=True)
class SensitivitySpec(KeyedSpec):
    """What decides a sensitivity campaign (its store key)."""

    campaign: dict
    base_samples: int
    confidence: float
    kind: str = "sensitivity"
    version: int = SPEC_VERSION

    def to_dict(self):
        """JSON-able dict (the store's ``spec.json``)."""
        return asdict(self)


def _outputs(rows, schema):
    """``(output, id, robot, values or None, note)`` of every bound x follower and switch count."""
    out = []
    for i in range(schema.n_followers):
        robot = schema.robot(i)
        for b in schema.bound_ids:
            m = [r.get(schema.margin(b, i)) for r in rows]
            applied = sum(v is not None for v in m)
            if applied < len(rows):
                out.append((f"{b}_{i}", b, robot, None, f"applied in {applied} of {len(rows)} runs: no "
                            "value to decompose where it did not apply"))
            else:
                out.append((f"{b}_{i}", b, robot, np.array(m, float), ""))
        switches = schema.switches(i)
        out.append((switches, "switches", robot, np.array([r[switches] for r in rows], float), ""))
    return out


def run_sensitivity(base, *, out, runs, perturb, semantics=None, seed=0, confidence=0.95, workers=None,
                    scheduler=None, force=False, progress=True, check_rate=None, yes=False):
    """Sobol indices of every bound's margin and switch count, per follower, over grouped perturbations.

    Parameters
    ----------
    base : formation_model.Scenario
    out : path-like
        Campaign folder (``store/``, ``runs.csv``, ``summary.json``,
        ``report.html``/``report.md``/``figures/``, ``campaign.json`` last).
    runs : int
        Budget: ``N (G + 2)`` runs are made, ``N`` the largest power of 2 that fits
        (:func:`base_samples`).
    perturb : sequence of str
        ``poses=M``, ``headings=A``, ``NAME=LO:HI``, ``disturbance=K``.
    semantics, seed, confidence, workers, scheduler, force, progress, check_rate, yes
        As :func:`campaigns.ensemble.run_ensemble`; ``seed`` scrambles the
        Sobol' sequence and seeds the bootstrap.

    Returns
    -------
    dict
        ``summary.json``: ``groups``, ``base_samples``, ``runs``, ``indices``
        (per output: ``output``, ``id``, ``robot``, ``evaluable``, ``note``
        and :func:`sobol_indices`'s fields).
    """
    from .ensemble import check_rate_of, seed_and_semantics, write_runs_csv
    from .points import PointRunner
    from .store import Store

    sample, _ = need_salib()
    seed, sem = seed_and_semantics(base, seed, semantics)
    if not 0 < confidence < 1:
        raise SpaceError("--confidence", confidence, "must satisfy 0 < confidence < 1")
    space = limit_state_space(perturb, base)
    groups = groups_of(space)
    G = len(set(groups))
    if G < 2:
        raise SpaceError("--perturb", list(perturb), f"one Sobol group ({groups[0]}): indices need at least two "
                         "groups of uncertainty to share the variance between")
    N = base_samples(runs, G)
    check_campaign_size("--runs", N * (G + 2), base, sem, yes)
    rate = check_rate_of(check_rate, sem)
    campaign = CampaignSpec("sensitivity", scenario_mod.to_raw(base), sem, space.specs, int(seed),
                            chunk_size_for(base, sem), check_rate=rate, parsed_space=space)
    sspec = SensitivitySpec(campaign.to_dict(), N, float(confidence))
    store = Store(out, sspec, force=force)
    out = Path(out)
    problem = {"num_vars": space.dimension, "names": space.names, "bounds": space.bounds.tolist(),
               "groups": groups}
    X = sample.sample(problem, N, calc_second_order=False, scramble=True, seed=seed)
    from tqdm import tqdm

    bar = tqdm(total=len(X), unit="run", desc="sensitivity", disable=not progress, dynamic_ncols=True)
    t0 = time.perf_counter()
    try:
        with PointRunner(campaign, store, workers=workers, scheduler=scheduler,
                         progress=bar.update) as runner:
            rows = runner.evaluate(X)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    indices = []
    for name, bid, robot, Y, note in _outputs(rows, campaign.schema):
        entry = {"output": name, "id": bid, "robot": robot, "evaluable": False, "note": note}
        if Y is not None and np.ptp(Y) <= CONSTANT_RTOL * max(1.0, float(np.max(np.abs(Y)))):
            entry["note"] = f"the same value {Y[0]:.6g} in every run (to round-off): no variance to decompose"
        elif Y is not None:
            entry.update(evaluable=True, **sobol_indices(problem, Y, confidence=confidence, seed=seed))
        indices.append(entry)
    summary = {"kind": "sensitivity", "scenario": base.name, "semantics": sem, "perturb": list(space.specs),
               "names": space.names, "groups": list(dict.fromkeys(groups)), "base_samples": N,
               "runs": len(rows), "runs_requested": runs, "seed": seed, "confidence": confidence,
               "resamples": RESAMPLES, "indices": indices, "solution_failed": stats.solution_failed(rows),
               "wall_time_s": wall, "runs_computed": runner.computed,
               "store_key": store.key,
               "method": ("Saltelli's design (SALib sobol sampler, scrambled Sobol' sequence, groups), "
                          "first-order (Saltelli 2010) and total (Jansen) estimators, bootstrap intervals"),
               "provenance": provenance()}
    store.open()
    for name in OUTPUTS:
        _remove(out / name)
    write_runs_csv(out / "runs.csv", campaign.schema, rows)
    atomic_write_text(out / "summary.json", jsonio.dumps(summary) + "\n")
    _write_report(out, summary)
    atomic_write_text(out / "campaign.json", jsonio.dumps({"kind": "sensitivity", "store_key": store.key,
                                                           "spec": campaign.to_dict(),
                                                           "sensitivity": sspec.to_dict(),
                                                           "provenance": provenance()}) + "\n")
    return summary


def _write_report(out, summary):
    """Bars of S1 and ST with their intervals, one panel per evaluable output, and the table."""
    from reports.page import figures_folder, new_figure, save_figure

    from .report import write_campaign_page

    folder = figures_folder(out)
    ev = [e for e in summary["indices"] if e["evaluable"]]
    figs = []
    if ev:
        cols = min(3, len(ev))
        nrows = math.ceil(len(ev) / cols)
        fig, axes = new_figure(nrows, cols, figsize=(4.2 * cols, 2.6 * nrows), squeeze=False)
        x = np.arange(len(summary["groups"]))
        for ax, e in zip(axes.flat, ev):
            ax.bar(x - 0.2, e["S1"], 0.4, yerr=e["S1_conf"], capsize=2, label="first order S")
            ax.bar(x + 0.2, e["ST"], 0.4, yerr=e["ST_conf"], capsize=2, label="total S_T")
            ax.set_xticks(x, summary["groups"], rotation=30, fontsize=7)
            ax.set_ylim(-0.1, 1.1)
            ax.set_title(f"{e['id']} {e['robot']}", fontsize=8)
        for ax in list(axes.flat)[len(ev):]:
            ax.set_visible(False)
        axes.flat[0].legend(fontsize=7)
        figs.append(save_figure(fig, folder, "sobol_indices"))
    intro = [f"Scenario {summary['scenario']}, {summary['semantics']} semantics, perturbed by "
             f"{', '.join(summary['perturb'])}; Sobol groups {', '.join(summary['groups'])}.",
             f"{summary['runs']} runs: Saltelli's design with N = {summary['base_samples']} base points "
             f"(N (G + 2)), seed {summary['seed']}; intervals: bootstrap ({summary['resamples']} resamples) at "
             f"{summary['confidence']:g}. Method: {summary['method']} (docs/rare-events.md).",
             f"{len(ev)} of {len(summary['indices'])} outputs evaluable; the others are listed with why."]
    table = []
    for e in summary["indices"]:
        if not e["evaluable"]:
            table.append([e["id"], e["robot"], "-", "n/e", "n/e", e["note"]])
            continue
        for k, g in enumerate(e["groups"]):
            table.append([e["id"], e["robot"], g, f"{e['S1'][k]:.3f} +- {e['S1_conf'][k]:.3f}",
                          f"{e['ST'][k]:.3f} +- {e['ST_conf'][k]:.3f}", ""])
    header = ["id", "robot", "group", "first order S", "total S_T", "note"]
    write_campaign_page(out, f"Sensitivity: {summary['scenario']}", intro, figs, [("Sobol indices", header, table)])


def _remove(path):
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)
