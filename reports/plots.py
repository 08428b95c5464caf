"""Drawing the report's figures with matplotlib, without pyplot.

Every ``*_plot`` function takes the dict of the matching ``*_data`` function
of :mod:`reports.figdata` and returns a :class:`matplotlib.figure.Figure`; it
computes nothing that a verdict depends on.  Figures are made with
``Figure(...)`` directly, never through ``pyplot``: no global figure
registry, no backend switch (``MPLBACKEND`` and the caller's backend stay as
they are), and rendering to PNG works on machines without a display because
``Figure.savefig`` picks the Agg canvas for the ``png`` format by itself.
Only the drawing modules (this one, :mod:`reports.figures`,
:func:`reports.matrix.verdict_matrix_plot`) import matplotlib.
"""

from __future__ import annotations

import io
import textwrap

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, FancyArrowPatch, Patch
from matplotlib.ticker import MaxNLocator

__all__ = [
    "figure_png",
    "paths_plot",
    "distances_plot",
    "mode_timeline_plot",
    "orientation_plot",
    "z2_plot",
    "switching_plot",
    "automaton_plot",
]

#: The paper's fig. 1 draws the leader in blue; followers take the next colours.
LEADER_COLOR = "tab:blue"
_FOLLOWER_COLORS = ["tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown",
                    "tab:pink", "tab:olive", "tab:cyan", "tab:gray"]
MODE_COLORS = {"following": "#4daf4a", "rendezvous": "#ff7f00", "avoidance": "#e41a1c"}
_SIGNAL_TITLES = {
    "eps_f": (r"$|\epsilon_f|$ [rad]", "eq. 11", "following"),
    "eps_rdv": (r"$|\epsilon_{rdv}|$ [rad]", "eq. 15", "rendezvous"),
    "gamma": (r"$|\gamma|$ [rad]", "eq. 20", "avoidance"),
}


def follower_color(i: int) -> str:
    """Colour of follower ``i`` (0-based), the same in every figure."""
    return _FOLLOWER_COLORS[i % len(_FOLLOWER_COLORS)]


def figure_png(fig, dpi: int = 110) -> bytes:
    """Render ``fig`` to PNG bytes.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    dpi : int, optional
        Resolution; 110 keeps a seven-figure HTML report near a megabyte.

    Returns
    -------
    bytes
        The PNG file content.
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    return buf.getvalue()


def _verdict_text(v: dict | None) -> str:
    if not v or v.get("holds") is None:
        return "not applicable"
    if v["holds"]:
        within = f" (within tolerance {v['atol']:.0e})" if v["margin"] < 0 else ""
        return f"holds, margin {v['margin']:.3g}{within}"
    return f"VIOLATED from t={v['first_violation_t']:.3g} s, margin {v['margin']:.3g}"


def paths_plot(data: dict):
    """Paths with obstacles and ``lambda_i``/``Lambda_i`` circles (the paper's fig. 1).

    Parameters
    ----------
    data : dict
        From :func:`reports.figdata.paths_data`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(7.5, 6.5))
    ax = fig.subplots()
    x, y, labels = data["x"], data["y"], data["labels"]
    for k, lab in enumerate(labels):
        c = LEADER_COLOR if k == 0 else follower_color(k - 1)
        ax.plot(x[:, k], y[:, k], color=c, lw=2.2 if k == 0 else 1.4,
                label=f"{lab} (leader)" if k == 0 else lab)
        ax.plot(x[0, k], y[0, k], "o", color=c, ms=6, mfc="white")
        ax.plot(x[-1, k], y[-1, k], "s", color=c, ms=6)
    obs = data["obstacles"]
    if len(obs):
        ax.plot(obs[:, 0], obs[:, 1], "kX", ms=10, label="obstacle")
    for snap in data["snapshots"]:
        for k in range(1, len(labels)):
            c = follower_color(k - 1)
            ax.add_patch(Circle((snap["x"][k], snap["y"][k]), snap["lambda"][k - 1],
                                fill=False, color=c, lw=1.0, ls="-", alpha=0.8))
            ax.add_patch(Circle((snap["x"][k], snap["y"][k]), snap["Lambda"][k - 1],
                                fill=False, color=c, lw=0.8, ls=":", alpha=0.8))
        for k in range(len(labels)):
            c = LEADER_COLOR if k == 0 else follower_color(k - 1)
            ax.plot(snap["x"][k], snap["y"][k], ".", color=c, ms=8)
        ax.annotate(f"t={snap['t']:.1f} s", (snap["x"][0], snap["y"][0]), textcoords="offset points",
                    xytext=(6, 6), fontsize=8, color=LEADER_COLOR)
    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], color="k", lw=1.0, label=r"$\lambda_i$ circle (avoidance starts)"),
                Line2D([], [], color="k", lw=0.8, ls=":", label=r"$\Lambda_i$ circle (avoidance ends)"),
                Line2D([], [], color="k", marker="o", mfc="white", ls="", label="start"),
                Line2D([], [], color="k", marker="s", ls="", label="end")]
    ax.legend(handles=handles, fontsize=8, loc="best")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Fig. 1 - paths of the robots; circles at the marked instants")
    ax.grid(alpha=0.3)
    return fig


def distances_plot(data: dict):
    """Distances ``z_1i`` to the leader with ``Delta_i`` and ``lambda_i`` lines (the paper's fig. 2).

    Parameters
    ----------
    data : dict
        From :func:`reports.figdata.distances_data`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(8, 4.5))
    ax = fig.subplots()
    t = data["t"]
    for i, lab in enumerate(data["labels"]):
        c = follower_color(i)
        ax.plot(t, data["z1"][:, i], color=c, lw=1.4, label=rf"$z_{{1}}$ {lab}")
        ax.axhline(data["Delta"][i], color=c, ls="--", lw=1.0, label=rf"$\Delta_i$ {lab} = {data['Delta'][i]:.3g} m")
    lam = np.unique(np.round(data["lambda"], 12))
    for j, lv in enumerate(lam):
        ax.axhline(lv, color="k", lw=1.2,
                   label=rf"$\lambda$ = {lv:.3g} m (avoidance below)" if j == 0 or len(lam) > 1 else None)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"distance to the leader $z_{1i}$ [m]")
    ax.set_title(r"Fig. 2 - distances to the leader, $\Delta_i$ levels (dashed) and $\lambda$ (black)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=2, loc="upper right")
    return fig


def mode_timeline_plot(data: dict):
    """Supervisor mode of each follower over time, events as ticks.

    Parameters
    ----------
    data : dict
        From :func:`reports.figdata.mode_timeline_data`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = len(data["labels"])
    fig = Figure(figsize=(8, 1.0 + 0.7 * n))
    ax = fig.subplots()
    t0, t1 = data["t_range"]
    span = max(t1 - t0, 1e-12)
    for i in range(len(data["labels"])):
        row = n - 1 - i
        for a, b, m in data["segments"][i]:
            # A visit at one instant only still gets a visible sliver.
            ax.broken_barh([(a, max(b - a, span * 2e-3))], (row - 0.35, 0.7),
                           color=MODE_COLORS.get(m, "0.6"))
        ev_t = [e[0] for e in data["events"][i]]
        ax.plot(ev_t, [row + 0.42] * len(ev_t), "v", color="k", ms=4)
    ax.set_yticks(range(n))
    ax.set_yticklabels(list(reversed(data["labels"])))
    ax.set_xlim(t0, t1)
    ax.set_ylim(-0.6, n - 0.3)
    ax.set_xlabel("t [s]")
    ax.set_title("Fig. 3 - supervisor mode per follower (triangles: switching events)")
    handles = [Patch(color=MODE_COLORS.get(m, "0.6"), label=m) for m in data["modes"]]
    handles.append(Line2D([], [], color="k", marker="v", ls="", ms=4, label="event"))
    ax.legend(handles=handles, fontsize=8, ncol=len(handles), loc="upper center",
              bbox_to_anchor=(0.5, -0.35 if n < 3 else -0.2))
    return fig


def orientation_plot(data: dict):
    """Orientation errors against their envelopes after each activation (eq. 11, 15, 20).

    Parameters
    ----------
    data : dict
        From :func:`reports.figdata.orientation_data`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    robots, signals = data["robots"], data["signals"]
    nr, nc = max(len(robots), 1), max(len(signals), 1)
    fig = Figure(figsize=(4.2 * nc, 2.6 * nr))
    axes = fig.subplots(nr, nc, squeeze=False)
    for r, rob in enumerate(robots):
        for c, sig in enumerate(signals):
            ax = axes[r][c]
            name, eq, mode = _SIGNAL_TITLES.get(sig, (sig, "", ""))
            p = data["panels"].get((rob, sig))
            segs = p["segments"] if p else []
            for k, s in enumerate(segs):
                ax.plot(s["t"], s["value"], color=follower_color(r), lw=1.3,
                        label="measured" if k == 0 else None)
                ax.plot(s["t"], s["bound"], color="k", ls="--", lw=1.0,
                        label=f"envelope {eq}" if k == 0 else None)
                ax.axvline(s["start"], color=MODE_COLORS.get(mode, "0.5"), lw=0.8, alpha=0.7)
            v = p["verdict"] if p else None
            ok = v is not None and v.get("holds") is not False
            ax.set_title(f"{rob} - {mode} ({eq})\n{_verdict_text(v)}", fontsize=9,
                         color="black" if ok else "#b00000")
            if not segs:
                ax.text(0.5, 0.5, f"never in {mode}", ha="center", va="center",
                        transform=ax.transAxes, color="0.4")
            else:
                ax.legend(fontsize=7, loc="upper right")
            ax.set_xlabel("t [s]", fontsize=8)
            ax.set_ylabel(name, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
    fig.suptitle("Fig. 4 - orientation errors against their envelopes, restarted at each activation "
                 "(vertical lines)", fontsize=10)
    fig.tight_layout()
    return fig


def z2_plot(data: dict):
    """``z_2i`` against ``Upsilon_i``, avoidance intervals shaded (eq. 3, Conjecture 5).

    Parameters
    ----------
    data : dict
        From :func:`reports.figdata.z2_data`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    n = len(data["labels"])
    fig = Figure(figsize=(8, 1.9 * n + 0.6))
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)
    t = data["t"]
    for i, lab in enumerate(data["labels"]):
        ax = axes[i][0]
        c = follower_color(i)
        for a, b in data["avoidance"][i]:
            ax.axvspan(a, b, color=MODE_COLORS["avoidance"], alpha=0.25, lw=0)
        ax.plot(t, data["z2"][:, i], color=c, lw=1.3, label=rf"$z_{{2}}$ {lab}")
        ups = data["Upsilon"][i]
        if np.isfinite(ups):
            ax.axhline(ups, color="k", ls="--", lw=1.0, label=rf"$\Upsilon_i$ = {ups:.3g}")
        v = data["verdicts"][i]
        ok = v is not None and v.get("holds") is not False
        text = _verdict_text(v) if np.isfinite(ups) else \
            "Upsilon_i undefined (1 + lambda_i - t_ca v_max <= 0), nothing to check"
        ax.set_title(f"{lab}: z2 <= Upsilon_i during avoidance - {text}", fontsize=9,
                     color="black" if ok else "#b00000")
        ax.set_ylabel(r"$z_{2i}$ [-]")
        ax.grid(alpha=0.3)
        handles, _ = ax.get_legend_handles_labels()
        handles.append(Patch(color=MODE_COLORS["avoidance"], alpha=0.25, label="avoidance active"))
        ax.legend(handles=handles, fontsize=7, loc="upper right")
    axes[-1][0].set_xlabel("t [s]")
    fig.suptitle(r"Fig. 5 - avoidance output $z_{2i}$ (eq. 3) against $\Upsilon_i$ (Conjecture 5)", fontsize=10)
    fig.tight_layout()
    return fig


def switching_plot(data: dict):
    """Switch counts per edge and dwell times per follower.

    Parameters
    ----------
    data : dict
        From :func:`reports.figdata.switching_data`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    labels = data["labels"]
    edges = sorted({e for pe in data["per_edge"] for e in pe})
    fig = Figure(figsize=(10, 3.8))
    a1, a2 = fig.subplots(1, 2)
    width = 0.8 / max(len(labels), 1)
    xs = np.arange(len(edges))
    for i, lab in enumerate(labels):
        counts = [data["per_edge"][i].get(e, 0) for e in edges]
        a1.bar(xs + (i - (len(labels) - 1) / 2) * width, counts, width, color=follower_color(i),
               label=f"{lab} ({data['verdict'][i]})")
    a1.set_xticks(xs)
    a1.set_xticklabels(edges, rotation=30, ha="right", fontsize=8)
    a1.set_ylabel("number of switches [-]")
    a1.yaxis.set_major_locator(MaxNLocator(integer=True))
    a1.set_title("switches per edge (legend: Zeno verdict)", fontsize=10)
    a1.legend(fontsize=8)
    if not edges:
        a1.text(0.5, 0.5, "no switch", ha="center", va="center", transform=a1.transAxes, color="0.4")
    any_dwell = False
    for i in range(len(labels)):
        d = data["dwell"][i]
        d = d[d > 0]
        if d.size:
            any_dwell = True
            a2.plot(d, np.full(d.size, i), "|", color=follower_color(i), ms=14, mew=2)
    a2.set_yticks(range(len(labels)))
    a2.set_yticklabels(labels)
    a2.set_ylim(-0.6, len(labels) - 0.4)
    if any_dwell:
        a2.set_xscale("log")
    else:
        a2.text(0.5, 0.5, "no completed mode visit", ha="center", va="center", transform=a2.transAxes,
                color="0.4")
    if data.get("threshold"):
        a2.axvline(data["threshold"], color="k", ls="--", lw=1.0,
                   label=f"chattering dwell {data['threshold']:.3g} s")
        a2.legend(fontsize=8)
    a2.set_xlabel("dwell time of completed mode visits [s]")
    a2.set_title("dwell times", fontsize=10)
    a2.grid(alpha=0.3, axis="x")
    fig.suptitle("Fig. 6 - switch counts and dwell times", fontsize=10)
    fig.tight_layout()
    return fig


def automaton_plot(data: dict):
    """The supervisor automaton, guards as edge labels (eq. 8).

    Parameters
    ----------
    data : dict
        From :func:`reports.figdata.automaton_data`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = Figure(figsize=(11, 8.5))
    ax = fig.subplots()
    # Spread the unit-circle layout so that the labels of opposite edges,
    # which sit at the apexes of their arcs, do not overlap.
    scale = 1.7
    pos = {n: (scale * px, scale * py) for n, (px, py) in data["pos"].items()}
    r_node = 0.42
    for n in data["nodes"]:
        px, py = pos[n]
        ax.add_patch(Circle((px, py), r_node, color=MODE_COLORS.get(n, "0.8"), alpha=0.35, zorder=2))
        ax.text(px, py, n, ha="center", va="center", fontsize=10, weight="bold", zorder=3)
    for u, v, name, label, rank in data["edges"]:
        (x0, y0), (x1, y1) = pos[u], pos[v]
        text = _wrap(f"{name}\n{label}" if label else name, 34)
        box = dict(boxstyle="round", fc="white", ec="0.6", alpha=0.95)
        if u == v:
            loop = FancyArrowPatch((x0 - 0.1, y0 + r_node), (x0 + 0.1, y0 + r_node),
                                   connectionstyle="arc3,rad=-2.2", arrowstyle="-|>", mutation_scale=12,
                                   lw=1.0, color="0.25", zorder=1)
            ax.add_patch(loop)
            ax.text(x0, y0 + r_node + 0.35 + 0.3 * rank, text, ha="center", va="bottom", fontsize=7,
                    bbox=box, zorder=4)
            continue
        rad = 0.32 + 0.2 * rank
        # Shorten the chord by the node radius at both ends so arrows meet
        # the node discs instead of their centres.
        d = np.hypot(x1 - x0, y1 - y0)
        ux, uy = (x1 - x0) / d, (y1 - y0) / d
        a0, a1 = (x0 + r_node * ux, y0 + r_node * uy), (x1 - r_node * ux, y1 - r_node * uy)
        arrow = FancyArrowPatch(a0, a1, connectionstyle=f"arc3,rad={rad}", arrowstyle="-|>",
                                mutation_scale=16, lw=1.2, color="0.25", zorder=1)
        ax.add_patch(arrow)
        # Label on the arc, a third of the way from the source: the labels
        # of the two edges of a hysteresis pair then sit at opposite ends
        # and those of arcs bowing into the centre do not meet there.
        # matplotlib's arc3 is the quadratic Bezier with control point
        # mid + rad*(dy, -dx).
        mx, my = (a0[0] + a1[0]) / 2, (a0[1] + a1[1]) / 2
        dx, dy = a1[0] - a0[0], a1[1] - a0[1]
        cx, cy = mx + rad * dy, my - rad * dx
        s_ = 0.33
        lx = (1 - s_) ** 2 * a0[0] + 2 * (1 - s_) * s_ * cx + s_ ** 2 * a1[0]
        ly = (1 - s_) ** 2 * a0[1] + 2 * (1 - s_) * s_ * cy + s_ ** 2 * a1[1]
        ax.text(lx, ly, text, ha="center", va="center", fontsize=7.5, bbox=box, zorder=4)
    xs = [q[0] for q in pos.values()]
    ys = [q[1] for q in pos.values()]
    ax.set_xlim(min(xs) - 1.3, max(xs) + 1.3)
    ax.set_ylim(min(ys) - 1.0, max(ys) + 0.8)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(f"Fig. 7 - supervisor automaton {data['name']!s} (eq. 7-8): locations, edges "
                 "(name, then guard)", fontsize=10)
    return fig


def _wrap(text: str, width: int) -> str:
    return "\n".join(textwrap.fill(line, width) for line in text.split("\n"))
