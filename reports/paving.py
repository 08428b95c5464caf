"""A paving of a parameter plane: ``paving.csv`` and its figure.

The boxes come from :func:`proofs.certify.pave`; their classes are proofs
(docs/certify.md): ``inside`` every kept condition holds at every point,
``outside`` the named condition fails at every point, ``boundary``
undecided at the resolution.  The figure draws the boxes (inside green,
boundary grey, outside one colour per refuting condition) and, where sympy
solves them, the closed-form zero sets of the conditions
(:func:`proofs.certify.boundary_curves`).  Like :mod:`reports.plots` it uses
``matplotlib.figure.Figure`` without pyplot.
"""

from __future__ import annotations

import csv
import io

from hybrid.atomic import atomic_write_text

__all__ = ["paving_rows", "write_paving_csv", "paving_figure", "COLUMNS"]

#: paving.csv columns; ``NAME_lo``/``NAME_hi`` per variable come first
COLUMNS = ("class", "condition", "margin_lo", "margin_hi", "undecided")
INSIDE_COLOR, BOUNDARY_COLOR = "#4daf4a", "#bdbdbd"
_OUTSIDE_COLORS = ["#e41a1c", "#377eb8", "#984ea3", "#ff7f00", "#a65628", "#f781bf", "#999999", "#66c2a5",
                   "#fc8d62", "#8da0cb"]


def paving_rows(paving):
    """One dict per leaf: ``NAME_lo``, ``NAME_hi`` per variable, then :data:`COLUMNS`."""
    rows = []
    for leaf in paving.leaves:
        row = {}
        for var, (lo, hi) in zip(paving.variables, leaf.bounds):
            row[f"{var.name}_lo"], row[f"{var.name}_hi"] = lo, hi
        enc = leaf.enclosure or ("", "")
        row.update({"class": leaf.cls, "condition": leaf.condition or "", "margin_lo": enc[0],
                    "margin_hi": enc[1], "undecided": " ".join(leaf.undecided)})
        rows.append(row)
    return rows


def write_paving_csv(path, paving):
    """Write ``paving.csv`` (floats as ``repr``: they round-trip)."""
    rows = paving_rows(paving)
    columns = [f"{v.name}_{end}" for v in paving.variables for end in ("lo", "hi")] + list(COLUMNS)
    buf = io.StringIO()
    w = csv.DictWriter(buf, columns, lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    atomic_write_text(path, buf.getvalue())


def paving_figure(paving, xname, yname, curves=(), title=""):
    """The paving of the ``(xname, yname)`` plane.

    Parameters
    ----------
    paving : proofs.certify.Paving
    xname, yname : str
        Variable names of the two axes.
    curves : sequence of (str, ndarray, ndarray)
        Condition id, x, y of closed-form boundaries.
    title : str

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.collections import PatchCollection
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch, Rectangle
    from matplotlib.ticker import NullFormatter

    names = [v.name for v in paving.variables]
    ix, iy = names.index(xname), names.index(yname)
    refuting = sorted(paving.refuting())
    colors = {cid: _OUTSIDE_COLORS[i % len(_OUTSIDE_COLORS)] for i, cid in enumerate(refuting)}
    fig = Figure(figsize=(7.5, 6))
    ax = fig.add_subplot()
    rects, faces = [], []
    for leaf in paving.leaves:
        (x0, x1), (y0, y1) = leaf.bounds[ix], leaf.bounds[iy]
        rects.append(Rectangle((x0, y0), x1 - x0, y1 - y0))
        faces.append(INSIDE_COLOR if leaf.cls == "inside" else BOUNDARY_COLOR if leaf.cls == "boundary"
                     else colors[leaf.condition])
    ax.add_collection(PatchCollection(rects, facecolors=faces, edgecolors="white", linewidths=0.2))
    for cid, xs, ys in curves:
        ax.plot(xs, ys, color="black", lw=1.2, ls="--")
        ax.annotate(cid, (xs[len(xs) // 2], ys[len(ys) // 2]), fontsize=7)
    vx, vy = paving.variables[ix], paving.variables[iy]
    ax.set_xlim(vx.lo, vx.hi)
    ax.set_ylim(vy.lo, vy.hi)
    if vx.scale == "log":
        ax.set_xscale("log")
        # labels on the decades only: minor labels of a short log range overlap
        ax.xaxis.set_minor_formatter(NullFormatter())
    if vy.scale == "log":
        ax.set_yscale("log")
        ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel(xname)
    ax.set_ylabel(yname)
    handles = [Patch(color=INSIDE_COLOR, label="inside: every condition on the plane holds"),
               Patch(color=BOUNDARY_COLOR, label="boundary: undecided at the resolution")]
    handles += [Patch(color=colors[c], label=f"outside: {c} fails") for c in refuting]
    ax.legend(handles=handles, fontsize=7, loc="best")
    ax.set_title(title, fontsize=8)
    return fig
