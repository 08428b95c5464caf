"""Self-contained HTML report: one file, figures inline, no external reference.

The page carries its own stylesheet and embeds every figure as a base64
``data:image/png`` URI, so it opens in any browser without network access
and can be mailed or archived as a single file.

Layout: the evidence over an ensemble (verdict matrix and headline
verdicts) when there is one, the short verdict summary of this trace (with
its verdict matrix when there is no ensemble), the paper's figures, then
the long tables.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path
from typing import Sequence

from hybrid.atomic import atomic_write_text
from .content import ReportFigure, Table, evidence_headlines, fmt, tables, verdict_lines

__all__ = ["render_html", "write_html", "table_html"]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1150px;margin:1.5em auto;
padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.5em}h2{font-size:1.2em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:1.6em}
table{border-collapse:collapse;font-size:.85em;margin:.5em 0}
td,th{border:1px solid #ccc;padding:.25em .5em;vertical-align:top;text-align:left}
th{background:#f2f2f2}tr.bad td{background:#fde8e8}tr.good td{background:#f1faf1}
.verdict{border:1px solid #bbb;padding:.6em 1em;border-radius:6px}
.verdict p{margin:.3em 0}.ok{color:#1a7f1a}.ko{color:#b00000;font-weight:600}.na{color:#666}
.banner{background:#b00000;color:white;padding:.6em 1em;border-radius:6px;font-weight:600}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:.9em;color:#444}
.note{font-size:.85em;color:#555}code{background:#f5f5f5;padding:0 .2em}
"""


def _cls(ok) -> str:
    return {True: "good", False: "bad", None: ""}[ok]


def _figure(f: ReportFigure) -> str:
    e = html.escape
    b64 = base64.b64encode(f.png).decode("ascii")
    return (f"<figure id='{e(f.name)}'><h3>{e(f.title)}</h3>"
            f"<img alt='{e(f.title)}' src='data:image/png;base64,{b64}'>"
            f"<figcaption>{e(f.caption)}</figcaption></figure>")


def table_html(tab: Table) -> list[str]:
    """A `Table` as HTML parts (its title an ``h2``, none for an empty title;
    cells escaped): the one HTML table writer."""
    e = html.escape
    parts = [f"<h2>{e(tab.title)}</h2>"] if tab.title else []
    if tab.note:
        parts.append(f"<p class='note'>{e(tab.note)}</p>")
    parts.append("<table><thead><tr>" + "".join(f"<th>{e(h)}</th>" for h in tab.header) + "</tr></thead><tbody>")
    for k, row in enumerate(tab.rows):
        ok = tab.ok[k] if k < len(tab.ok) else None
        parts.append(f"<tr class='{_cls(ok)}'>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>")
    parts.append("</tbody></table>")
    return parts


def render_html(doc: dict, figures: Sequence[ReportFigure]) -> str:
    """Render the report page.

    Parameters
    ----------
    doc : dict
        The ``verdicts.json`` document (see :mod:`reports.verdicts`).
    figures : sequence of ReportFigure
        Figures in display order; those with ``lead`` set open the report.

    Returns
    -------
    str
        A complete HTML5 document.
    """
    e = html.escape
    lead = [f for f in figures if f.lead]
    rest = [f for f in figures if not f.lead]
    parts = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
             f"<title>Report: {e(doc['scenario'])} ({e(doc['semantics'])})</title>",
             f"<style>{_CSS}</style></head><body>",
             f"<h1>Supervisory leader-follower controller: report for <code>{e(doc['scenario'])}</code></h1>",
             f"<p>Semantics <b>{e(doc['semantics'])}</b>; variants: {e(fmt(doc['variants']) or 'defaults')}.</p>"]
    if doc["status"] != "finished":
        parts.append(f"<p class='banner'>The run ended early: status {e(doc['status'])}. "
                     f"{e(doc.get('message', ''))}</p>")
    head = evidence_headlines(doc)
    if head is not None:
        parts += [_figure(f) for f in lead]
        parts += table_html(head)
        lead = []
    parts.append("<h2>Verdict of this trace</h2><div class='verdict'>")
    for topic, text, ok in verdict_lines(doc):
        cls = {True: "ok", False: "ko", None: "na"}[ok]
        parts.append(f"<p><b>{e(topic)}:</b> <span class='{cls}'>{e(text)}</span></p>")
    parts.append("</div>")
    parts += [_figure(f) for f in lead]
    if rest:
        parts.append("<h2>Figures</h2>")
        parts += [_figure(f) for f in rest]
    for tab in tables(doc):
        parts += table_html(tab)
    if doc.get("summary"):
        parts.append("<h2>Run summary</h2><table><tbody>")
        parts += [f"<tr><th>{e(k)}</th><td>{e(fmt(v))}</td></tr>" for k, v in doc["summary"].items()]
        parts.append("</tbody></table>")
    if doc.get("provenance"):
        parts.append(f"<p class='note'>Provenance: {e(fmt(doc['provenance']))}</p>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_html(path: str | Path, doc: dict, figures: Sequence[ReportFigure]) -> Path:
    """Render the report and write it atomically to ``path``.

    Parameters
    ----------
    path : str or pathlib.Path
        Destination, conventionally ``DIR/report.html``.
    doc : dict
        The ``verdicts.json`` document.
    figures : sequence of ReportFigure

    Returns
    -------
    pathlib.Path
    """
    return atomic_write_text(path, render_html(doc, figures))
