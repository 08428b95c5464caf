"""Markdown report with its figures as PNG files beside it.

``report.md`` references ``figures/<name>.png`` relative to itself; both are
written atomically, the figures first, so a reader of a finished
``report.md`` never meets a missing or half-written image.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from hybrid.atomic import atomic_write_bytes, atomic_write_text
from .content import ReportFigure, Table, evidence_headlines, fmt, tables, verdict_lines

__all__ = ["render_markdown", "write_markdown", "table_markdown"]


def _cell(s: str) -> str:
    # A pipe or a newline inside a cell would break the table.
    return str(s).replace("|", "\\|").replace("\n", " ")


def _figure(f: ReportFigure, figure_dir: str) -> list[str]:
    return [f"### {f.title}", "", f"![{f.title}]({figure_dir}/{f.name}.png)", "", f.caption, ""]


def table_markdown(tab: Table) -> list[str]:
    """A `Table` as Markdown lines (its title a level-2 heading, none for an
    empty title; ``|`` and newlines inside cells escaped): the one Markdown
    table writer."""
    out = [f"## {tab.title}", ""] if tab.title else []
    if tab.note:
        out += [tab.note, ""]
    out.append("| " + " | ".join(_cell(h) for h in tab.header) + " |")
    out.append("|" + "---|" * len(tab.header))
    out += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in tab.rows]
    out.append("")
    return out


def render_markdown(doc: dict, figures: Sequence[ReportFigure], figure_dir: str = "figures") -> str:
    """Render the report as GitHub-flavoured Markdown.

    Same layout as the HTML report (:mod:`reports.html`): evidence, verdict
    summary, figures, then the tables.

    Parameters
    ----------
    doc : dict
        The ``verdicts.json`` document.
    figures : sequence of ReportFigure
        Figures in display order; referenced as ``figure_dir/<name>.png``;
        those with ``lead`` set open the report.
    figure_dir : str, optional
        Folder of the PNG files, relative to the Markdown file.

    Returns
    -------
    str
    """
    lead = [f for f in figures if f.lead]
    rest = [f for f in figures if not f.lead]
    out = [f"# Supervisory leader-follower controller: report for `{doc['scenario']}`", "",
           f"Semantics **{doc['semantics']}**; variants: {fmt(doc['variants']) or 'defaults'}.", ""]
    if doc["status"] != "finished":
        out += [f"> **The run ended early: status {doc['status']}.** {doc.get('message', '')}", ""]
    head = evidence_headlines(doc)
    if head is not None:
        for f in lead:
            out += _figure(f, figure_dir)
        out += table_markdown(head)
        lead = []
    out += ["## Verdict of this trace", ""]
    for topic, text, ok in verdict_lines(doc):
        mark = {True: "OK", False: "FAIL", None: "-"}[ok]
        out.append(f"- **{topic}** [{mark}]: {text}")
    out.append("")
    for f in lead:
        out += _figure(f, figure_dir)
    if rest:
        out += ["## Figures", ""]
        for f in rest:
            out += _figure(f, figure_dir)
    for tab in tables(doc):
        out += table_markdown(tab)
    if doc.get("summary"):
        out += ["## Run summary", "", "| quantity | value |", "|---|---|"]
        out += [f"| {_cell(k)} | {_cell(fmt(v))} |" for k, v in doc["summary"].items()]
        out.append("")
    if doc.get("provenance"):
        out += [f"Provenance: {fmt(doc['provenance'])}", ""]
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
