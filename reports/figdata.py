"""The data behind every figure of the report, as plain dicts of arrays.

Each function here is paired with a ``*_plot`` function of
:mod:`reports.plots` that only draws what it is given (the
``*_numerical_data`` / ``*_plot`` split of ``sympy.physics.control``).  This
module never imports matplotlib, so tests and other programs can use the
numbers without a display or a plotting backend.

The envelope curves of figures 4 and 5 are evaluated by the same bound
callables the checks of :mod:`reports.checks` use, so a curve drawn in a
figure is exactly the bound its verdict was computed against.
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from .bounds import interval_bounds
from .intervals import mode_intervals

__all__ = [
    "MODE_ORDER",
    "paths_data",
    "distances_data",
    "mode_timeline_data",
    "envelope_segments",
    "orientation_data",
    "z2_data",
    "switching_data",
    "automaton_data",
]

#: Supervisor locations in the order used for the timeline's rows and colours.
MODE_ORDER = ("following", "rendezvous", "avoidance")


def paths_data(t, x, y, labels, obstacles, lam, Lam, instants) -> dict:
    """Paths of all robots, obstacles, and safety circles at chosen instants (paper's fig. 1).

    Parameters
    ----------
    t : array_like, shape (n,)
        Time axis [s].
    x, y : array_like, shape (n, N)
        Positions [m]; column 0 is the leader.
    labels : sequence of str, length N
        Robot labels, leader first.
    obstacles : array_like, shape (N_o, 2)
        Static obstacle positions [m] (Remark 4: robots at rest).
    lam, Lam : array_like, shape (N - 1,)
        Safety radii ``lambda_i`` and exit radii ``Lambda_i`` of the
        followers [m] (section 3, sets ``X_lambda``, ``X_Lambda``).
    instants : sequence of float
        Times [s] at which the circles are drawn; each is snapped to the
        last sample at or before it.

    Returns
    -------
    dict
        ``x``, ``y`` (n, N); ``labels``; ``obstacles`` (N_o, 2);
        ``snapshots``: list of ``{"t", "x" (N,), "y" (N,), "lambda"
        (N-1,), "Lambda" (N-1,)}``.
    """
    t = np.asarray(t, float)
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    obstacles = np.asarray(obstacles, float).reshape(-1, 2)
    snaps = []
    for ti in instants:
        k = max(int(np.searchsorted(t, ti, side="right")) - 1, 0)
        snaps.append({"t": float(t[k]), "x": x[k].copy(), "y": y[k].copy(),
                      "lambda": np.asarray(lam, float), "Lambda": np.asarray(Lam, float)})
    return {"x": x, "y": y, "labels": list(labels), "obstacles": obstacles, "snapshots": snaps}


def distances_data(t, z1, labels, Delta, lam) -> dict:
    """Distances to the leader with the ``Delta_i`` and ``lambda_i`` levels (paper's fig. 2).

    Parameters
    ----------
    t : array_like, shape (n,)
        Time axis [s].
    z1 : array_like, shape (n, n_f)
        ``z_1i``, distance of each follower to the leader [m] (eq. 2).
    labels : sequence of str, length n_f
        Follower labels.
    Delta : array_like, shape (n_f,)
        ``Delta_i = delta_i + v_L,max T_f_bar`` [m] (after eq. 12).
    lam : array_like, shape (n_f,)
        ``lambda_i`` [m]: the distance below which avoidance starts.

    Returns
    -------
    dict
        ``t``, ``z1``, ``labels``, ``Delta``, ``lambda``.
    """
    return {"t": np.asarray(t, float), "z1": np.asarray(z1, float), "labels": list(labels),
            "Delta": np.asarray(Delta, float), "lambda": np.asarray(lam, float)}


def mode_timeline_data(t, modes, labels, events) -> dict:
    """Mode of each follower over time, with its events.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time axis [s].
    modes : array_like of str, shape (n, n_f)
        Supervisor location of each follower at every sample (eq. 7-8).
    labels : sequence of str, length n_f
        Follower labels, also the agent labels of ``events``.
    events : iterable
        Objects with ``t``, ``agent``, ``edge``, ``source``, ``target``
        (``hybrid.Event``).

    Returns
    -------
    dict
        ``labels``; ``segments``: per follower a list of ``(start, end,
        mode)`` [s]; ``events``: per follower a list of ``(t, edge,
        source, target)``; ``modes``: the mode names in display order.
    """
    t = np.asarray(t, float)
    modes = np.asarray(modes)
    segs, evs = [], []
    present = set(np.unique(modes).tolist())
    order = [m for m in MODE_ORDER if m in present] + sorted(present - set(MODE_ORDER))
    for i, lab in enumerate(labels):
        s = []
        for m in order:
            s += [(iv.start, iv.end, m) for iv in mode_intervals(t, modes[:, i], m)]
        segs.append(sorted(s))
        evs.append([(float(e.t), e.edge, e.source, e.target) for e in events if e.agent == lab])
    return {"labels": list(labels), "segments": segs, "events": evs, "modes": order,
            "t_range": (float(t[0]), float(t[-1]))}


def envelope_segments(t, value, bound: Callable, intervals: Sequence) -> list[dict]:
    """Signal and envelope on each interval where an envelope applies.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time axis [s].
    value : array_like, shape (n,)
        The checked signal (e.g. ``|eps_f|`` [rad]).
    bound : callable
        ``bound(ts, interval) -> array``, the same callable given to
        :func:`reports.bounds.check_upper_bound`.
    intervals : sequence
        Intervals of application (``ModeInterval`` or ``(start, end)``).

    Returns
    -------
    list of dict
        One ``{"start", "t", "value", "bound"}`` per non-empty interval.
    """
    t = np.asarray(t, float)
    value = np.asarray(value, float)
    out = []
    for iv in intervals:
        a, b = interval_bounds(iv)
        sel = (t >= a) & (t <= b)
        if not sel.any():
            continue
        ts = t[sel]
        out.append({"start": float(a), "t": ts, "value": value[sel],
                    "bound": np.broadcast_to(np.asarray(bound(ts, iv), float), ts.shape).copy()})
    return out


def orientation_data(panels: Sequence[dict]) -> dict:
    """Orientation errors against their envelopes, one panel per (follower, error).

    Parameters
    ----------
    panels : sequence of dict
        Each ``{"robot", "signal", "equation", "mode", "segments",
        "verdict"}``: ``signal`` is one of ``"eps_f"`` (eq. 11, following),
        ``"eps_rdv"`` (eq. 15, rendezvous), ``"gamma"`` (eq. 20,
        avoidance); ``segments`` comes from :func:`envelope_segments`;
        ``verdict`` is the ``BoundResult.to_dict()`` of that check.

    Returns
    -------
    dict
        ``robots`` (row order), ``signals`` (column order), ``panels``
        keyed by ``(robot, signal)``.
    """
    robots, signals = [], []
    by_key = {}
    for p in panels:
        if p["robot"] not in robots:
            robots.append(p["robot"])
        if p["signal"] not in signals:
            signals.append(p["signal"])
        by_key[(p["robot"], p["signal"])] = p
    return {"robots": robots, "signals": signals, "panels": by_key}


def z2_data(t, z2, labels, Upsilon, avoidance, verdicts) -> dict:
    """Avoidance output ``z_2i`` against ``Upsilon_i`` (eq. 3, Conjecture 5).

    Parameters
    ----------
    t : array_like, shape (n,)
        Time axis [s].
    z2 : array_like, shape (n, n_f)
        ``z_2i = max(0, (1 + Lambda_i)/(1 + d_ci) - 1)`` (dimensionless, eq. 3).
    labels : sequence of str
        Follower labels.
    Upsilon : array_like, shape (n_f,)
        ``Upsilon_i = (1 + Lambda_i)/(1 + lambda_i - t_ca v_max) - 1``
        (Conjecture 5); ``nan`` where it is not defined.
    avoidance : sequence of sequence of (start, end)
        Per follower, the avoidance intervals [s] (shaded).
    verdicts : sequence of dict
        Per follower, the ``BoundResult.to_dict()`` of the ``z_2i <=
        Upsilon_i`` check (shown in the legend).

    Returns
    -------
    dict
        ``t``, ``z2``, ``labels``, ``Upsilon``, ``avoidance``, ``verdicts``.
    """
    return {"t": np.asarray(t, float), "z2": np.asarray(z2, float), "labels": list(labels),
            "Upsilon": np.asarray(Upsilon, float),
            "avoidance": [[tuple(map(float, iv)) for iv in a] for a in avoidance],
            "verdicts": list(verdicts)}


def switching_data(t, modes, labels, zeno: dict) -> dict:
    """Switch counts per edge and dwell times per follower.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time axis [s].
    modes : array_like of str, shape (n, n_f)
        Supervisor location of each follower at every sample.
    labels : sequence of str
        Follower labels (keys of ``zeno["agents"]``).
    zeno : dict
        ``hybrid.analyze_switching(trace).to_dict()``; its ``agents[label]``
        has ``switches``, ``per_edge``, ``dwell_min``, ``verdict``.

    Returns
    -------
    dict
        ``labels``; ``per_edge``: per follower ``{edge: count}``;
        ``verdict``: per follower; ``dwell``: per follower an array of the
        durations [s] of the closed mode visits (a visit still open at the
        end of the trace is not a dwell time); ``dwell_min``: per follower,
        from ``zeno``; ``threshold``: the chattering dwell of ``zeno``.
    """
    t = np.asarray(t, float)
    modes = np.asarray(modes)
    dwell = []
    for i in range(len(labels)):
        d = []
        for m in np.unique(modes[:, i]):
            d += [iv.end - iv.start for iv in mode_intervals(t, modes[:, i], m) if iv.closed]
        dwell.append(np.sort(np.asarray(d, float)))
    agents = zeno.get("agents", {})
    return {
        "labels": list(labels),
        "per_edge": [dict(agents.get(lab, {}).get("per_edge", {})) for lab in labels],
        "verdict": [agents.get(lab, {}).get("verdict", "none") for lab in labels],
        "dwell_min": [agents.get(lab, {}).get("dwell_min") for lab in labels],
        "dwell": dwell,
        "threshold": zeno.get("dwell"),
    }


def automaton_data(graph) -> dict:
    """Nodes, edges and guard labels of a supervisor automaton, with a layout.

    Parameters
    ----------
    graph : networkx.MultiDiGraph
        ``Automaton.graph``: locations as nodes; edges keyed by edge name
        with the guard text as ``label`` (eq. 8).

    Returns
    -------
    dict
        ``name``; ``nodes``: list of names; ``pos``: name -> (x, y) on a
        circle, in :data:`MODE_ORDER` first; ``edges``: list of ``(source,
        target, name, label, rank)`` where ``rank`` numbers the parallel
        edges between the same pair (used to bend them apart).
    """
    nodes = list(graph.nodes)
    ordered = [n for n in MODE_ORDER if n in nodes] + [n for n in nodes if n not in MODE_ORDER]
    m = len(ordered)
    # Fixed positions (not a force layout) so the drawing is reproducible:
    # first location on top, the others clockwise.
    pos = {n: (float(np.sin(2 * np.pi * k / m)), float(np.cos(2 * np.pi * k / m)))
           for k, n in enumerate(ordered)}
    edges, seen = [], {}
    for u, v, key, data in graph.edges(keys=True, data=True):
        pair = (u, v)
        rank = seen.get(pair, 0)
        seen[pair] = rank + 1
        edges.append((u, v, str(key), str(data.get("label", "")), rank))
    return {"name": graph.graph.get("name", ""), "nodes": ordered, "pos": pos, "edges": edges}
