"""Campaign reports: figures, a self-contained ``report.html`` and ``report.md``.

The report opens with the verdict matrix of :mod:`reports.matrix` (bounds x
followers, colour = the fraction of the runs where the bound applied in which
it holds, ``holds/applicable (of runs)`` and its interval in the cell; grey
``n/e`` where it applied in no run), then the
figures (fractions with interval whiskers, margin histograms against the
bound, switch counts, runs per second; sweep heatmaps), then the tables.
Figures are PNG files in ``figures/``; the page is written by
:mod:`reports.page` (the HTML inlines the figures, base64, so that it stands
alone), :func:`write_campaign_page` giving the campaigns' layout. Drawing
lives here, apart from the numerics (:mod:`campaigns.stats`,
:mod:`campaigns.sweep`); the columns read are those of the campaign's
:class:`campaigns.rows.RowSchema`.
"""

from __future__ import annotations

import numpy as np

from reports.matrix import count_text, verdict_matrix_data, verdict_matrix_plot
from reports.page import Image, figures_folder, new_figure, save_figure, text_table, write_page

__all__ = ["write_ensemble_report", "write_sweep_report", "write_campaign_page"]


def _matrix_figure(verdicts, folder):
    """The verdict matrix of :mod:`reports.matrix` (the report opens with it)."""
    fig = verdict_matrix_plot(verdict_matrix_data(verdicts),
                              title="runs where the verdict holds / runs where it applied (of runs counted)")
    return save_figure(fig, folder, "verdict_matrix")


def _fractions_figure(verdicts, folder):
    """Each fraction with its interval; a not-evaluable verdict is a grey ``n/e`` without a point."""
    labels = [f"{v['id']} {v['robot'] or ''}  {count_text(v)}" for v in verdicts]
    ev = np.array([v["fraction"] is not None for v in verdicts], bool)
    f = np.array([np.nan if v["fraction"] is None else v["fraction"] for v in verdicts], float)
    lo = np.array([np.nan if v["ci"] is None else v["ci"][0] for v in verdicts], float)
    hi = np.array([np.nan if v["ci"] is None else v["ci"][1] for v in verdicts], float)
    fig, ax = new_figure(figsize=(7, 0.22 * len(verdicts) + 1))
    y = np.arange(len(verdicts))
    ax.errorbar(f[ev], y[ev], xerr=[f[ev] - lo[ev], hi[ev] - f[ev]], fmt="o", ms=3, capsize=2)
    for k in np.flatnonzero(~ev):
        ax.text(0.5, k, "not evaluable (applied in no run)", ha="center", va="center", fontsize=6, color="0.45")
    ax.set_yticks(y, labels, fontsize=6)
    ax.invert_yaxis()
    ax.set_xlim(-0.02, 1.02)
    ax.set_xlabel("fraction of the runs where it applied (Clopper-Pearson interval)")
    return save_figure(fig, folder, "verdict_fractions")


#: Bins of a margin histogram.
MARGIN_BINS = 20


def _margin_bins(m):
    """:data:`MARGIN_BINS`, or one bin when the margins span only a few ulps
    (numpy cannot cut 20 finite bins out of ``[0.5, 0.5 + 1e-16]``: the
    closest approach at ``lambda`` itself, located as an event, in many runs)."""
    lo, hi = float(np.min(m)), float(np.max(m))
    return MARGIN_BINS if hi - lo > 1e-9 * max(1.0, abs(lo), abs(hi)) else 1


def _margin_figure(rows, schema, folder):
    n = schema.n_followers
    shown = [b for b in schema.bound_ids if any(r.get(schema.margin(b, i)) is not None for r in rows
                                                for i in range(n))]
    if not shown:
        return None
    cols = 3
    nrows = -(-len(shown) // cols)
    fig, axes = new_figure(nrows, cols, figsize=(11, 2.6 * nrows), squeeze=False)
    for ax, b in zip(axes.flat, shown):
        for i in range(n):
            m = [v for v in (r.get(schema.margin(b, i)) for r in rows) if v is not None]
            if m:
                # one filled outline per histogram (ax.hist draws a patch per bin)
                counts, edges = np.histogram(m, bins=_margin_bins(m))
                ax.stairs(counts, edges, fill=True, alpha=0.5, label=schema.robot(i))
        ax.axvline(0.0, color="red", lw=1, label="bound (margin 0)")
        ax.set_title(b, fontsize=8)
        ax.set_xlabel("margin (bound - signal)", fontsize=7)
    for ax in list(axes.flat)[len(shown):]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=6)
    return save_figure(fig, folder, "margins")


def _switches_figure(rows, schema, folder):
    fig, ax = new_figure(figsize=(6, 3))
    for i in range(schema.n_followers):
        s = [r[schema.switches(i)] for r in rows]
        ax.hist(s, bins=np.arange(min(s), max(s) + 2) - 0.5, alpha=0.5, label=schema.robot(i))
    ax.set_xlabel("supervisor switches per run")
    ax.set_ylabel("runs")
    ax.legend(fontsize=7)
    return save_figure(fig, folder, "switches")


def _speed_figure(rows, summary, folder):
    fig, ax = new_figure(figsize=(6, 3))
    ax.hist([r["wall_time_s"] for r in rows], bins=20)
    rate = summary.get("runs_per_s")
    ax.set_title(f"runs per second (this invocation): {rate:.3g}" if rate else "all runs resumed from the store")
    ax.set_xlabel("wall time of one run (simulation + reduction) [s]")
    return save_figure(fig, folder, "runs_per_second")


def _fmt(x):
    return "" if x is None else f"{x:.4g}" if isinstance(x, float) else str(x)


def write_campaign_page(out_dir, title, intro, figures, tables):
    """``report.html`` and ``report.md`` of a campaign (:func:`reports.page.write_page`).

    The first figure (the verdict matrix, or the admissible region) opens the
    page, then the ``intro`` paragraphs, the other figures and the tables
    (``(caption, header, rows)``, any cell values).
    """
    images = [Image(f) for f in figures]
    write_page(out_dir, title, [*images[:1], *intro, *images[1:],
                                *(text_table(caption, header, rows) for caption, header, rows in tables)])


def write_ensemble_report(out_dir, summary, rows, schema):
    """Figures, ``report.html`` and ``report.md`` of an ensemble (``schema``: its
    :class:`campaigns.rows.RowSchema`, the columns of ``rows``)."""
    folder = figures_folder(out_dir)
    verdicts = summary["verdicts"]
    figs = [_matrix_figure(verdicts, folder), _fractions_figure(verdicts, folder),
            _margin_figure(rows, schema, folder), _switches_figure(rows, schema, folder),
            _speed_figure(rows, summary, folder)]
    intro = [f"Scenario {summary['scenario']}, {summary['semantics']} semantics, {summary['runs']} runs "
             f"perturbed by {', '.join(summary['perturb'])} (campaign seed {summary['seed']}). A verdict is "
             f"counted over the runs where it applied (a bound of the registry: decided at least once in the "
             f"run); its fraction holds/applicable comes with its {summary['interval']} interval at "
             f"confidence {summary['interval_confidence']:.6g}. A verdict that applied in no run is not "
             f"evaluable (n/e): no fraction, no interval.",
             "Stopping: " + summary["stopping"]["text"],
             f"For comparison, the Chernoff-Hoeffding bound needs {summary['hoeffding_runs']} runs for a "
             f"half-width of {summary['hoeffding_half_width']:g} at {summary['confidence']:g}."]
    chk = summary.get("solution_check")
    if chk:
        bound = f", residual bound {chk['factor']:g} (atol + rtol |x|)" if chk.get("factor") else ""
        worst = "" if chk.get("worst_residual") is None else f", worst residual {chk['worst_residual']:.3g}"
        intro.append(f"Solution check (a run counts only if it is a solution of the model): {chk['checked']} of "
                     f"the {summary['runs']} runs checked, each with probability {chk['rate']:g}{bound}; "
                     f"{len(chk['failed'])} failed{worst}.")
    failed = summary.get("solution_failed") or []
    if failed:
        intro.append(f"{len(failed)} of the {summary['runs']} runs failed the solution check and are left out "
                     f"of every verdict: runs {', '.join(map(str, failed))}.")
    header = ["id", "robot", "holds/applicable (of runs)", "fraction", "interval", "worst margin", "worst run",
              "median margin"]
    table = [[v["id"], v["robot"] or "", count_text(v), "n/e" if v["fraction"] is None else f"{v['fraction']:.3f}",
              "-" if v["ci"] is None else f"[{v['ci'][0]:.3f}, {v['ci'][1]:.3f}]", _fmt(v["worst_margin"]),
              _fmt(v["worst_run"]), _fmt((v["quantiles"] or {}).get("0.5"))] for v in verdicts]
    write_campaign_page(out_dir, f"Ensemble: {summary['scenario']}", intro, [f for f in figs if f is not None],
                        [("Verdicts", header, table)])


def _merged_ids(ids):
    """``["a[0]", "a[1]"]`` -> ``"a[0,1]"``; other lists joined with `` = ``."""
    heads = {i.rsplit("[", 1)[0] for i in ids}
    if len(ids) > 1 and len(heads) == 1 and all(i.endswith("]") and i.rsplit("[", 1)[1][:-1].isdigit()
                                                for i in ids):
        return f"{heads.pop()}[{','.join(i.rsplit('[', 1)[1][:-1] for i in ids)}]"
    return " = ".join(ids)


def _distinct(margins, ids):
    """Groups of ``ids`` with identical margins (followers with equal parameters): (label, margin)."""
    groups = []
    for cid in ids:
        m = margins[cid]
        for g in groups:
            if np.array_equal(m, g[1], equal_nan=True):
                g[0].append(cid)
                break
        else:
            groups.append(([cid], m))
    return [(_merged_ids(g), m) for g, m in groups]


def _sweep_side_text(independent, dependent, margins, grid_names):
    """The panel beside the map: the conditions the swept names do not reach, with their margins."""
    fail = [c for c in independent if not c["holds"]]
    lines = [f"independent of {', '.join(grid_names)}", f"({len(independent)} conditions, one margin each):", ""]
    if fail:
        lines.append(f"fail ({len(fail)}):")
        lines += [f"  {c['id']:<24} {_fmt(c['margin']):>9}" for c in fail]
    held = len(independent) - len(fail)
    if held:
        lines += ["", f"hold: {held} more (report table)"]
    everywhere = [cid for cid in dependent if np.all(np.isfinite(margins[cid]))
                  and not np.min(margins[cid]) < 0 < np.max(margins[cid])]
    if everywhere:
        lines += ["", "dependent, no sign change here:"]
        lines += [f"  {cid:<24} {'holds' if np.min(margins[cid]) >= 0 else 'fails'}" for cid in everywhere]
    return "\n".join(lines)


def _sweep_figure(grid_names, axes, margins, dependent, independent, admissible):
    """Map (2-D) or curves (1-D) of the dependent conditions, the independent ones listed beside it."""
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 5))
    ax, side = fig.subplots(1, 2, gridspec_kw={"width_ratios": [3, 1.35]})
    side.axis("off")
    side.text(0.0, 1.0, _sweep_side_text(independent, dependent, margins, grid_names), va="top", ha="left",
              family="monospace", fontsize=7, transform=side.transAxes)
    varying = [cid for cid in dependent if np.nanmin(margins[cid]) < 0 < np.nanmax(margins[cid])]
    hatched = False
    if len(grid_names) == 2:
        x, y = axes[1], axes[0]
        if dependent:
            stack = np.array([np.where(np.isnan(margins[c]), -np.inf, margins[c]) for c in dependent])
            low = np.ma.masked_invalid(stack.min(axis=0))
            # Red below 0, green above, each side to its own extreme: a thin admissible wedge stays green.
            scale = float(np.max(np.abs(low))) if low.count() else 1.0
            scale = scale if scale > 0 else 1.0
            lo = min(float(low.min()), -1e-3 * scale) if low.count() else -1.0
            hi = max(float(low.max()), 1e-3 * scale) if low.count() else 1.0
            im = ax.pcolormesh(x, y, low, cmap="RdYlGn", norm=TwoSlopeNorm(0.0, lo, hi), alpha=0.6,
                               shading="nearest")
            fig.colorbar(im, ax=ax, fraction=0.04, pad=0.02, label="min margin of these conditions")
            hatched = bool(low.count()) and low.min() < 0 <= low.max()
            if hatched:
                ax.contourf(x, y, low.filled(-np.inf), levels=[0.0, np.inf], colors="none", hatches=["//"])
        for n, (label, m) in enumerate(_distinct(margins, varying)):
            colour = f"C{n % 10}"
            cs = ax.contour(x, y, m, levels=[0.0], linewidths=1.6, colors=[colour])
            ax.clabel(cs, fmt={0.0: label}, fontsize=7, colors=[colour])
        if admissible.any() and not admissible.all():
            ax.contour(x, y, admissible.astype(float), levels=[0.5], colors=["k"], linewidths=2.2,
                       linestyles="--")
        ax.set_xlabel(grid_names[1])
        ax.set_ylabel(grid_names[0])
    else:
        x = axes[0]
        for label, m in _distinct(margins, [c for c in dependent if np.ptp(np.nan_to_num(margins[c])) > 0]):
            ax.plot(x, m, label=label)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xlabel(grid_names[0])
        ax.set_ylabel(f"margin of the conditions depending on {grid_names[0]}")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    if not dependent:
        ax.text(0.5, 0.5, f"no condition depends on {', '.join(grid_names)}", ha="center", va="center",
                transform=ax.transAxes)
    if len(grid_names) == 1 and admissible.any():
        ax.fill_between(x, 0, 1, where=admissible, transform=ax.get_xaxis_transform(), color="green",
                        alpha=0.15)
    n_fail = sum(not c["holds"] for c in independent)
    held = [c for c in dependent if np.all(margins[c] >= 0)]
    where = ("hatched: all of them hold; " if hatched
             else "all of them hold everywhere; " if dependent and len(held) == len(dependent) else "") + (
        f"no point is admissible: {n_fail} independent condition(s) fail everywhere (right)" if n_fail
        else "all conditions hold inside the dashed line" if admissible.any() and len(grid_names) == 2
        else "all conditions hold where shaded green" if admissible.any() else "no point is admissible")
    ax.set_title(f"{'zero contour' if len(grid_names) == 2 else 'margin'} of each condition depending on "
                 f"{', '.join(grid_names)}\n{where}", fontsize=9)
    return fig


def write_sweep_report(out_dir, summary, grid_names, axes, margins, first_failed, fractions):
    """Map (1-D: curves) of the conditions that depend on the swept names, and verdict fractions.

    The 2-D map colours the smallest margin over the conditions that depend on
    the swept names (``summary["dependent_conditions"]``, see
    :func:`campaigns.sweep.condition_dependence`) and draws the zero contour of
    each of them that changes sign, labelled with its id; the conditions that
    do not depend on them (``summary["independent_conditions"]``, one margin
    each) are listed beside the map, and in full in a table of the report.

    Parameters
    ----------
    out_dir : path-like
    summary : dict
        The sweep's ``summary.json``; without ``dependent_conditions`` every
        condition counts as dependent.
    grid_names : list of str
    axes : list of ndarray
        Grid values per name.
    margins : dict of str to ndarray
        Condition id -> margin over the grid.
    first_failed : ndarray of str
        ``""`` where admissible.
    fractions : dict of str to ndarray or None
        Verdict column -> fraction over the grid (with ``--runs``).
    """
    folder = figures_folder(out_dir)
    figs = []
    dependent = list(summary.get("dependent_conditions", margins))
    independent = list(summary.get("independent_conditions", []))
    admissible = np.asarray(first_failed) == ""
    if len(grid_names) in (1, 2):
        figs.append(save_figure(_sweep_figure(grid_names, axes, margins, dependent, independent, admissible), folder,
                          "admissible"))
    if len(grid_names) == 2:
        x, y = axes[1], axes[0]
        # One panel per verdict whose fraction changes over the grid (the constant ones
        # are in grid.csv): a handful of panels instead of one page per verdict.
        varying = {col: f for col, f in (fractions or {}).items() if np.ptp(f) > 0}
        if varying:
            cols = min(3, len(varying))
            nrows = -(-len(varying) // cols)
            fig, axs = new_figure(nrows, cols, figsize=(4.2 * cols, 3.4 * nrows), squeeze=False)
            for ax, (col, f) in zip(axs.flat, varying.items()):
                im = ax.pcolormesh(x, y, f, cmap="RdYlGn", vmin=0, vmax=1, shading="nearest")
                ax.set_xlabel(grid_names[1], fontsize=7)
                ax.set_ylabel(grid_names[0], fontsize=7)
                ax.set_title(col.removeprefix("fraction_"), fontsize=7)
            for ax in list(axs.flat)[len(varying):]:
                ax.axis("off")
            fig.colorbar(im, ax=axs, fraction=0.02, label="fraction of runs")
            figs.append(save_figure(fig, folder, "fractions"))
    elif len(grid_names) == 1 and fractions:
        x = axes[0]
        fig, ax = new_figure(figsize=(7, 4))
        for col, f in fractions.items():
            ax.plot(x, f, marker="o", ms=3, label=col)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel(grid_names[0])
        ax.set_ylabel("fraction of runs")
        ax.legend(fontsize=5)
        figs.append(save_figure(fig, folder, "fractions"))
    counts = {}
    for name in np.asarray(first_failed).ravel():
        counts[name or "(admissible)"] = counts.get(name or "(admissible)", 0) + 1
    names = " x ".join(grid_names)
    intro = [f"Sweep of {summary['scenario']} over {names}: {summary['points']} points, "
             f"{summary['admissible_points']} admissible (margins of proofs' numeric twins, no simulation)."]
    fail = [c for c in independent if not c["holds"]]
    if independent:
        intro.append(f"{len(independent)} conditions do not depend on {', '.join(grid_names)} (one margin over "
                     f"the whole grid, table below); "
                     + (f"{len(fail)} of them fail everywhere: "
                        + ", ".join(f"{c['id']} ({_fmt(c['margin'])})" for c in fail) + "." if fail
                        else "all of them hold."))
    intro.append(f"The map shows the {len(dependent)} conditions that do: " + ", ".join(dependent) + "."
                 if dependent else f"No condition depends on {', '.join(grid_names)}.")
    if summary.get("dependence_rule"):
        intro.append("Dependence: " + summary["dependence_rule"] + ".")
    if summary.get("runs_per_point"):
        intro.append(f"{summary['runs_per_point']} runs per grid point (fractions in grid.csv).")
    tables = [("First failing condition", ["condition", "grid points"], sorted(counts.items()))]
    if dependent:
        rows = []
        for cid in dependent:
            m = np.asarray(margins[cid], float)
            rows.append([cid, _fmt(float(np.nanmin(m))) if np.isfinite(m).any() else "nan",
                         _fmt(float(np.nanmax(m))) if np.isfinite(m).any() else "nan",
                         int(np.sum(~(m >= 0)))])
        tables.append((f"Conditions depending on {', '.join(grid_names)}",
                       ["condition", "min margin", "max margin", "points with margin < 0 or nan"], rows))
    if independent:
        tables.append((f"Conditions independent of {', '.join(grid_names)}",
                       ["condition", "equation", "margin", "holds"],
                       [[c["id"], c["equation"], _fmt(c["margin"]), "yes" if c["holds"] else "NO"]
                        for c in independent]))
    write_campaign_page(out_dir, f"Sweep: {summary['scenario']}", intro, figs, tables)
