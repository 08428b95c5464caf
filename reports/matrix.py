"""The verdict matrix: bounds x followers, coloured by the fraction of runs where each holds.

Input is the list of verdicts of the campaign ``summary.json`` contract
(issue 12, :class:`campaigns.stats.Verdict`): dicts ``{"id", "robot",
"holds", "applicable", "runs", "fraction", "ci": [low, high]}`` where
``runs`` is the number of runs counted, ``applicable`` those in which the
verdict applied, ``holds`` those in which it applied and held, ``fraction =
holds / applicable`` and ``ci`` its confidence interval; a verdict with
``applicable = 0`` is *not evaluable* (``fraction`` and ``ci`` null: a grey
cell ``n/e (0 of runs)``). ``applicable`` may be left out, meaning
``runs``. ``robot`` is ``null`` for run-wide verdicts (``finished``,
``no_contact``), shown in a column ``run``.  A single trace is the case
``runs = 1`` (:func:`single_run_verdicts`).

:func:`verdict_matrix_data` returns the numbers (no matplotlib);
:func:`verdict_matrix_plot` draws them on a :class:`matplotlib.figure.Figure`
(imported only there).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from . import registry

__all__ = ["RUN_COLUMN", "verdict_matrix_data", "verdict_matrix_plot", "single_run_verdicts", "count_text"]

#: Column label of the run-wide verdicts (``robot`` null).
RUN_COLUMN = "run"

#: Fractions outside [0.15, 0.85] fall on the dark ends of the RdYlGn colour
#: map, where black text is hard to read: their cells get white text.
_LIGHT_TEXT_BELOW, _LIGHT_TEXT_ABOVE = 0.15, 0.85

_REQUIRED = ("id", "robot", "holds", "runs", "fraction", "ci")


def single_run_verdicts(bounds: Sequence[dict], status: str | None = None) -> list[dict]:
    """The verdicts of one trace in the shape of the campaign contract.

    Parameters
    ----------
    bounds : sequence of dict
        ``verdicts.json["bounds"]`` (``id``, ``robot``, ``holds``).
    status : str, optional
        The run status; when given, a run-wide verdict ``finished``
        (``status == "finished"``) is added.

    Returns
    -------
    list of dict
        ``runs = 1``, ``applicable = 1``, ``holds`` 1 or 0, ``fraction`` 1.0
        or 0.0, ``ci`` equal to ``[fraction, fraction]`` (one run carries no
        interval: it is one sample); a bound that never applied has
        ``applicable = 0``, ``holds = 0``, ``fraction = None`` and
        ``ci = None``.
    """
    out = []
    for b in bounds:
        if b["holds"] is None:
            out.append({"id": b["id"], "robot": b["robot"], "holds": 0, "applicable": 0, "runs": 1,
                        "fraction": None, "ci": None})
        else:
            f = 1.0 if b["holds"] else 0.0
            out.append({"id": b["id"], "robot": b["robot"], "holds": int(b["holds"]), "applicable": 1, "runs": 1,
                        "fraction": f, "ci": [f, f]})
    if status is not None:
        f = 1.0 if status == "finished" else 0.0
        out.append({"id": "finished", "robot": None, "holds": int(f), "applicable": 1, "runs": 1, "fraction": f,
                    "ci": [f, f]})
    return out


def _applicable(v: dict) -> int:
    return int(v["runs"] if v.get("applicable") is None else v["applicable"])


def count_text(v: dict) -> str:
    """``holds/applicable (of runs)``, or ``n/e (0 of runs)`` for a verdict that is not evaluable.

    Parameters
    ----------
    v : dict
        One verdict of the contract (module docstring).

    Returns
    -------
    str
        E.g. ``14/493 (of 500)``; ``n/e (0 of 500)`` when it applied in
        none of the runs.
    """
    a = _applicable(v)
    if a == 0:
        return f"n/e (0 of {int(v['runs'])})"
    return f"{int(v['holds'])}/{a} (of {int(v['runs'])})"


def verdict_matrix_data(verdicts: Sequence[dict]) -> dict:
    """Arrange verdicts as a matrix of rows (verdict ids) by columns (followers).

    Parameters
    ----------
    verdicts : sequence of dict
        The ``summary.json`` contract (module docstring).

    Returns
    -------
    dict
        ``rows``: verdict ids, the registry's bounds first in
        :data:`reports.registry.BOUNDS` order, then the others in order of
        appearance; ``columns``: followers in order of appearance, then
        :data:`RUN_COLUMN` if any verdict is run-wide; ``fraction``,
        ``ci_low``, ``ci_high`` (rows, columns) float arrays, ``nan`` where
        there is no verdict or it is not evaluable; ``holds``,
        ``applicable``, ``runs`` (rows, columns) int arrays (0 where absent);
        ``present`` (rows, columns) bool; ``equations``: per row the equation
        of a registered bound, else ``""``.

    Raises
    ------
    ValueError
        A verdict lacks a key of the contract, has ``applicable`` outside
        ``[0, runs]`` or ``holds`` outside ``[0, applicable]``, or a
        fraction or interval although it is not evaluable; the message
        names the verdict and the key.
    """
    for k, v in enumerate(verdicts):
        missing = [key for key in _REQUIRED if key not in v]
        if missing:
            raise ValueError(f"verdicts[{k}] ({v.get('id')!r}): missing key(s) {', '.join(missing)}")
        name = f"verdicts[{k}] ({v['id']!r}, {v['robot']!r})"
        a = _applicable(v)
        if not 0 <= a <= int(v["runs"]):
            raise ValueError(f"{name}: applicable = {a} is not in [0, runs = {v['runs']}]")
        if not 0 <= int(v["holds"]) <= a:
            raise ValueError(f"{name}: holds = {v['holds']} is not in [0, " +
                             (f"runs = {v['runs']}]" if v.get("applicable") is None else f"applicable = {a}]"))
        if a == 0 and (v["fraction"] is not None or v["ci"] is not None):
            raise ValueError(f"{name}: not evaluable (applicable = 0) but has a fraction or interval")
    known = [b.id for b in registry.BOUNDS]
    seen = list(dict.fromkeys(v["id"] for v in verdicts))
    rows = [i for i in known if i in seen] + [i for i in seen if i not in known]
    robots = list(dict.fromkeys(v["robot"] for v in verdicts if v["robot"] is not None))
    columns = robots + ([RUN_COLUMN] if any(v["robot"] is None for v in verdicts) else [])
    shape = (len(rows), len(columns))
    frac, lo, hi = (np.full(shape, np.nan) for _ in range(3))
    holds, applicable, runs = (np.zeros(shape, int) for _ in range(3))
    present = np.zeros(shape, bool)
    for v in verdicts:
        r = rows.index(v["id"])
        c = columns.index(RUN_COLUMN if v["robot"] is None else v["robot"])
        present[r, c] = True
        holds[r, c], applicable[r, c], runs[r, c] = int(v["holds"]), _applicable(v), int(v["runs"])
        if v["fraction"] is not None:
            frac[r, c] = float(v["fraction"])
        if v["ci"] is not None:
            lo[r, c], hi[r, c] = (float(x) for x in v["ci"])
    eqs = [registry.get(i).equation if i in known else "" for i in rows]
    return {"rows": rows, "columns": columns, "fraction": frac, "ci_low": lo, "ci_high": hi, "holds": holds,
            "applicable": applicable, "runs": runs, "present": present, "equations": eqs}


def _cell_text(d: dict, r: int, c: int) -> str:
    """``holds/applicable (of runs)`` and the interval; ``n/e (0 of runs)``; one run: holds / VIOLATED / n/a."""
    if not d["present"][r, c]:
        return ""
    n, a = d["runs"][r, c], d["applicable"][r, c]
    if n == 1:
        return "n/a" if a == 0 else ("holds" if d["holds"][r, c] else "VIOLATED")
    text = count_text({"holds": d["holds"][r, c], "applicable": a, "runs": n})
    if a and np.isfinite(d["ci_low"][r, c]):
        text += f"\n[{d['ci_low'][r, c]:.2f}, {d['ci_high'][r, c]:.2f}]"
    return text


def verdict_matrix_plot(data: dict, title: str = "Verdict matrix"):
    """Draw the verdict matrix (red = never holds, green = always, grey = not evaluable).

    Parameters
    ----------
    data : dict
        From :func:`verdict_matrix_data`.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
        Each cell shows ``holds/applicable (of runs)`` and the interval
        (colour: ``holds / applicable``); a verdict that applied in no run is
        grey, ``n/e (0 of runs)``, without interval; a single run shows
        ``holds``, ``VIOLATED`` or ``n/a``.
    """
    from matplotlib import colormaps
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    nr, nc = len(data["rows"]), len(data["columns"])
    # constrained layout: the labels are placed in the drawing pass that saves the figure
    fig = Figure(figsize=(2.0 + 1.5 * max(nc, 1), 0.9 + 0.42 * max(nr, 1)), layout="constrained")
    ax = fig.subplots()
    cmap = colormaps["RdYlGn"].with_extremes(bad="0.85")
    frac = np.ma.masked_invalid(data["fraction"])
    im = ax.imshow(frac, cmap=cmap, vmin=0.0, vmax=1.0, aspect="auto")
    for r in range(nr):
        for c in range(nc):
            if not data["present"][r, c]:
                # No such verdict (a run-wide column for a per-follower bound): blank, not "n/a".
                ax.add_patch(Rectangle((c - 0.5, r - 0.5), 1, 1, color="white", zorder=1))
                continue
            f = data["fraction"][r, c]
            dark = np.isfinite(f) and not _LIGHT_TEXT_BELOW <= f <= _LIGHT_TEXT_ABOVE
            ax.text(c, r, _cell_text(data, r, c), ha="center", va="center", fontsize=7, zorder=2,
                    color="white" if dark else "black")
    ax.set_xticks(range(nc))
    ax.set_xticklabels(data["columns"], fontsize=8)
    ax.xaxis.tick_top()
    ax.set_yticks(range(nr))
    ax.set_yticklabels([f"{i} ({e})" if e else i for i, e in zip(data["rows"], data["equations"])], fontsize=8)
    cb = fig.colorbar(im, ax=ax, fraction=0.04, pad=0.02)
    cb.set_label("fraction of the runs where it applied in which it holds", fontsize=8)
    ax.set_title(title, fontsize=10)
    return fig
