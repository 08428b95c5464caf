"""Markdown report with its figures as PNG files beside it.

``report.md`` references ``figures/<name>.png`` relative to itself; both are
written atomically, the figures first, so a reader of a finished
``report.md`` never meets a missing or half-written image.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from hybrid.atomic import atomic_write_bytes, atomic_write_text
from .content import ReportFigure, fmt, tables, verdict_lines

__all__ = ["render_markdown", "write_markdown"]


def _cell(s: str) -> str:
    # A pipe or a newline inside a cell would break the table.
    return str(s).replace("|", "\\|").replace("\n", " ")


def render_markdown(doc: dict, figures: Sequence[ReportFigure], figure_dir: str = "figures") -> str:
    """Render the report as GitHub-flavoured Markdown.

    Parameters
    ----------
    doc : dict
        The ``verdicts.json`` document.
    figures : sequence of ReportFigure
        Figures in display order; referenced as ``figure_dir/<name>.png``.
    figure_dir : str, optional
        Folder of the PNG files, relative to the Markdown file.

    Returns
    -------
    str
    """
    out = [f"# Supervisory leader-follower controller: report for `{doc['scenario']}`", "",
           f"Semantics **{doc['semantics']}**; variants: {fmt(doc['variants']) or 'defaults'}.", ""]
    if doc["status"] != "finished":
        out += [f"> **The run ended early: status {doc['status']}.** {doc.get('message', '')}", ""]
    out += ["## Verdict", ""]
    for topic, text, ok in verdict_lines(doc):
        mark = {True: "OK", False: "FAIL", None: "-"}[ok]
        out.append(f"- **{topic}** [{mark}]: {text}")
    out.append("")
    for tab in tables(doc):
        out += [f"## {tab.title}", ""]
        if tab.note:
            out += [tab.note, ""]
        out.append("| " + " | ".join(_cell(h) for h in tab.header) + " |")
        out.append("|" + "---|" * len(tab.header))
        out += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in tab.rows]
        out.append("")
    if doc.get("summary"):
        out += ["## Run summary", "", "| quantity | value |", "|---|---|"]
        out += [f"| {_cell(k)} | {_cell(fmt(v))} |" for k, v in doc["summary"].items()]
        out.append("")
    out += ["## Figures", ""]
    for f in figures:
        out += [f"### {f.title}", "", f"![{f.title}]({figure_dir}/{f.name}.png)", "", f.caption, ""]
    return "\n".join(out)


def write_markdown(out_dir: str | Path, doc: dict, figures: Sequence[ReportFigure]) -> Path:
    """Write ``out_dir/figures/*.png`` then ``out_dir/report.md``, each atomically.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        Report folder.
    doc : dict
        The ``verdicts.json`` document.
    figures : sequence of ReportFigure

    Returns
    -------
    pathlib.Path
        Path of ``report.md``.
    """
    out_dir = Path(out_dir)
    for f in figures:
        atomic_write_bytes(out_dir / "figures" / f"{f.name}.png", f.png)
    return atomic_write_text(out_dir / "report.md", render_markdown(doc, figures))
