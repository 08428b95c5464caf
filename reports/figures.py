"""Assembling the seven figures of the report from a checked trace.

Pairs each :mod:`reports.figdata` function with its :mod:`reports.plots`
function and renders it to PNG.  The orientation and ``z_2i`` figures take
their envelopes and verdicts from the same :class:`reports.checks.Check`
objects that ``verdicts.json`` is written from, so a figure cannot disagree
with the verdicts.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from . import figdata, matrix, plots, registry
from .checks import Check
from .content import LEAD_FIGURE, ReportFigure
from .intervals import mode_intervals

__all__ = ["snapshot_instants", "make_figures", "verdict_matrix_figure"]

#: The orientation envelopes of fig. 4, one column each.
_ORIENTATION = (registry.EQ11, registry.EQ15, registry.EQ20)


def snapshot_instants(t, modes, max_avoidance: int = 2) -> list[float]:
    """Instants at which fig. 1 draws the safety circles.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time axis [s].
    modes : array_like of str, shape (n, n_f)
        Supervisor modes.
    max_avoidance : int, optional
        How many avoidance activations (earliest first, any follower) to show.

    Returns
    -------
    list of float
        The start, the first avoidance activations, and the end [s], sorted,
        without duplicates.
    """
    t = np.asarray(t, float)
    modes = np.asarray(modes)
    starts = sorted(iv.start for i in range(modes.shape[1])
                    for iv in mode_intervals(t, modes[:, i], "avoidance"))
    return sorted({float(t[0]), float(t[-1]), *starts[:max_avoidance]})


def make_figures(
    t,
    sig: dict,
    labels: Sequence[str],
    leader_label: str,
    params: dict,
    derived: dict,
    obstacles,
    checks: Sequence[Check],
    zeno: dict,
    events,
    graph,
) -> list[ReportFigure]:
    """Render the figures of the report.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time axis [s].
    sig : dict
        ``formation_model.signals`` output.
    labels : sequence of str
        Follower labels.
    leader_label : str
        Label of the leader in fig. 1.
    params : dict
        Scenario parameters (``lambda``, ``Lambda`` per follower).
    derived : dict
        ``proofs.check(...).derived`` (``Delta``, ``Upsilon``).
    obstacles : array_like, shape (N_o, 2)
        Obstacle positions [m].
    checks : sequence of Check
        From :func:`reports.registry.evaluate`.
    zeno : dict
        ``analyze_switching(trace).to_dict()``.
    events : sequence of hybrid.Event
        Discrete events of the trace.
    graph : networkx.MultiDiGraph or None
        Supervisor automaton graph; fig. 7 is omitted when ``None``.

    Returns
    -------
    list of ReportFigure
    """
    n_f = len(labels)
    lam = np.broadcast_to(np.asarray(params["lambda"], float), (n_f,))
    Lam = np.broadcast_to(np.asarray(params["Lambda"], float), (n_f,))
    by = {(c.result.id, c.result.robot): c for c in checks}
    figs = []

    d1 = figdata.paths_data(t, sig["x"], sig["y"], [leader_label, *labels], obstacles, lam, Lam,
                            snapshot_instants(t, sig["mode"]))
    figs.append(ReportFigure(
        "fig1_paths", "Fig. 1 - paths with obstacles and safety circles",
        "Paths of the leader (blue, thick) and the followers; circles open at the start, squares at "
        "the end. Around each follower, at the marked instants (the start, the first avoidance "
        "activations, the end), the solid circle has radius lambda_i (another robot or an obstacle "
        "inside it starts the avoidance control) and the dotted one radius Lambda_i (avoidance ends "
        "when all are outside). Obstacles are crosses.",
        plots.figure_png(plots.paths_plot(d1))))

    d2 = figdata.distances_data(t, sig["z1"], labels, derived["Delta"], lam)
    figs.append(ReportFigure(
        "fig2_distances", "Fig. 2 - distances to the leader",
        "Distance z_1i of each follower to the leader (eq. 2). Dashed lines: Delta_i = delta_i + "
        "v_L,max T_f_bar, the zone the following control must keep (bound "
        f"{registry.FOLLOWING_ZONE.id}); "
        "black line: lambda, the distance below which the collision avoidance starts.",
        plots.figure_png(plots.distances_plot(d2))))

    d3 = figdata.mode_timeline_data(t, sig["mode"], labels, events)
    figs.append(ReportFigure(
        "fig3_modes", "Fig. 3 - supervisor modes",
        "Active controller of each follower over time (U1 following, U2 rendezvous, U3 avoidance, "
        "eq. 7-8); triangles mark the switching events of the trace.",
        plots.figure_png(plots.mode_timeline_plot(d3))))

    panels = []
    for bound in _ORIENTATION:
        for lab in labels:
            c = by[(bound.id, lab)]
            panels.append({"robot": lab, "signal": bound.signal, "equation": c.result.equation,
                           "segments": figdata.envelope_segments(t, c.value, c.bound, c.intervals),
                           "verdict": c.result.to_dict()})
    d4 = figdata.orientation_data(panels)
    figs.append(ReportFigure(
        "fig4_orientation", "Fig. 4 - orientation errors against their envelopes",
        "Rows: followers; columns: |eps_f| under U1 against eq. 11, |eps_rdv| under U2 against "
        "eq. 15, |gamma| under U3 against eq. 20. Each envelope (dashed) restarts at the activation "
        "of its controller (vertical line) from the error at that instant; panel titles give the "
        "verdict and worst margin of the same check as in verdicts.json.",
        plots.figure_png(plots.orientation_plot(d4))))

    z2c = [by[(registry.Z2_UPSILON.id, lab)] for lab in labels]
    # The avoidance visits, as the eq. 20 check found them (that of z_2i has
    # none when Upsilon_i is undefined).
    avo = [[iv.as_tuple() for iv in by[(registry.EQ20.id, lab)].intervals] for lab in labels]
    # The level drawn is the bound the check used: none where Upsilon_i is undefined.
    ups = [np.nan if c.bound is None else float(c.bound) for c in z2c]
    d5 = figdata.z2_data(t, sig["z2"], labels, ups, avo, [c.result.to_dict() for c in z2c])
    figs.append(ReportFigure(
        "fig5_z2", "Fig. 5 - avoidance output against Upsilon",
        "z_2i = max(0, (1 + Lambda_i)/(1 + d_ci) - 1) (eq. 3) for each follower, avoidance intervals "
        "shaded, and the level Upsilon_i of Conjecture 5 (dashed) when it is defined "
        "(1 + lambda_i - t_ca v_max > 0).",
        plots.figure_png(plots.z2_plot(d5))))

    d6 = figdata.switching_data(t, sig["mode"], labels, zeno)
    figs.append(ReportFigure(
        "fig6_switching", "Fig. 6 - switch counts and dwell times",
        "Left: number of switches of each follower per supervisor edge, with the Zeno verdict of "
        "the switching analysis. Right: durations of the completed mode visits (log scale) against "
        "the dwell time below which alternations count as chattering.",
        plots.figure_png(plots.switching_plot(d6))))

    if graph is not None:
        d7 = figdata.automaton_data(graph)
        figs.append(ReportFigure(
            "fig7_automaton", "Fig. 7 - supervisor automaton",
            "The supervisor of one follower as a hybrid automaton (eq. 7-8): locations and edges "
            "with their guards; the hysteresis pairs delta/Delta and lambda/Lambda appear as "
            "distinct thresholds on opposite edges.",
            plots.figure_png(plots.automaton_plot(d7))))
    return figs


def verdict_matrix_figure(doc: dict) -> ReportFigure | None:
    """The figure that opens the report: the verdict matrix.

    Parameters
    ----------
    doc : dict
        The ``verdicts.json`` document.  With an ``ensemble``, its verdicts
        (holds/applicable (of runs), interval in the cell); without, the bounds of the
        single trace (one run: holds or violated).

    Returns
    -------
    ReportFigure or None
        ``None`` when there is nothing to show (no trace and no ensemble).
    """
    ens = doc.get("ensemble")
    if ens:
        verdicts = ens["verdicts"]
        title = (f"Verdict matrix over {ens['runs']} runs (cell: runs where it holds / runs where it applied "
                 f"(of runs), interval)")
        caption = (f"Rows: verdicts (the bounds of reports.registry first); columns: followers, and 'run' for "
                   f"run-wide verdicts. Colour: fraction of the runs where the verdict applied in which it holds "
                   f"(red 0, green 1, grey: not evaluable, n/e, it applied in none of the {ens['runs']} runs); "
                   f"each cell gives holds/applicable (of runs) and the interval at confidence "
                   f"{ens['confidence']}.")
    else:
        verdicts = matrix.single_run_verdicts(doc["bounds"], doc["status"] if doc["bounds"] else None)
        title = "Verdicts of this trace (one run)"
        caption = ("Rows: the bounds of reports.registry and whether the run finished; columns: followers. "
                   "Green: holds, red: violated, grey: never applied on this trace. One trace is one sample; "
                   "run an ensemble for how often each verdict holds.")
    if not verdicts:
        return None
    fig = matrix.verdict_matrix_plot(matrix.verdict_matrix_data(verdicts), title=title)
    return ReportFigure(LEAD_FIGURE, "Verdict matrix", caption, plots.figure_png(fig), lead=True)
