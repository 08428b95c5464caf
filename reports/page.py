"""A report page: one description rendered as ``report.html`` (figures inline) and ``report.md`` (figures linked).

The campaign reports (ensemble, sweep, rare events, sensitivity,
falsification) describe their page as a title and a sequence of blocks (a
paragraph is a plain string, :class:`Bullets`, :class:`Image`,
:class:`reports.content.Table`) and write it here: tables through the one
table writer of each form (:func:`reports.markdown.table_markdown`,
:func:`reports.html.table_html`), figures as PNG files of the page's
``figures/`` folder (:func:`figures_folder`, :func:`save_figure`), inlined
(base64) in the HTML so that the page stands alone.
"""

from __future__ import annotations

import base64
import html
import shutil
from dataclasses import dataclass
from pathlib import Path

from hybrid.atomic import atomic_write_text
from .content import Table
from .html import table_html
from .markdown import table_markdown

__all__ = ["Bullets", "Image", "text_table", "page_markdown", "page_html", "write_page", "new_figure", "save_figure",
           "figures_folder", "FIGURES", "DPI"]

#: The page's figure folder, relative to the page.
FIGURES = "figures"
#: Figure resolution [dots per inch]: legible, and a report stays well under 1 MB.
DPI = 90

_STYLE = ("body{font-family:sans-serif;max-width:1100px;margin:auto}img{max-width:100%}"
          "table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px}")


@dataclass(frozen=True)
class Bullets:
    """A bulleted list (one item a line)."""

    items: tuple


@dataclass(frozen=True)
class Image:
    """A PNG figure of the page's ``figures/`` folder.

    Attributes
    ----------
    path : pathlib.Path
        The file (read when the HTML is rendered).
    alt : str or None
        Its text alternative; default: the file's stem.
    """

    path: Path
    alt: str | None = None

    @property
    def text(self):
        """The text alternative."""
        return self.path.stem if self.alt is None else self.alt


def text_table(title, header, rows):
    """A :class:`reports.content.Table` of any values (each cell its ``str``)."""
    return Table(title, [str(h) for h in header], [[str(c) for c in r] for r in rows])


def _markdown(block):
    if isinstance(block, Table):
        return table_markdown(block)
    if isinstance(block, Image):
        return [f"![{block.text}]({FIGURES}/{block.path.name})", ""]
    if isinstance(block, Bullets):
        return [*(f"- {item}" for item in block.items), ""]
    return [str(block), ""]


def _html(block):
    if isinstance(block, Table):
        return table_html(block)
    if isinstance(block, Image):
        data = base64.b64encode(Path(block.path).read_bytes()).decode()
        return [f'<figure><img alt="{html.escape(block.text)}" src="data:image/png;base64,{data}"></figure>']
    if isinstance(block, Bullets):
        return ["<ul>" + "".join(f"<li>{html.escape(str(item))}</li>" for item in block.items) + "</ul>"]
    return [f"<p>{html.escape(str(block))}</p>"]


def page_markdown(title, blocks):
    """The page as Markdown text (figures linked as ``figures/NAME.png``).

    Parameters
    ----------
    title : str
        The level-1 heading (Markdown: inline code is kept as written).
    blocks : sequence
        ``str`` (a paragraph), :class:`Bullets`, :class:`Image` or
        :class:`reports.content.Table`, in page order.

    Returns
    -------
    str
    """
    lines = [f"# {title}", ""]
    for block in blocks:
        lines += _markdown(block)
    return "\n".join(lines)


def page_html(title, blocks):
    """The page as one self-contained HTML document (figures inline); see :func:`page_markdown`."""
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{html.escape(title)}</title>"
             f"<style>{_STYLE}</style></head><body><h1>{html.escape(title)}</h1>"]
    for block in blocks:
        parts += _html(block)
    parts.append("</body></html>")
    return "".join(parts)


def write_page(out_dir, title, blocks):
    """Write ``report.html`` and ``report.md`` of a page into ``out_dir`` (each atomically)."""
    atomic_write_text(Path(out_dir) / "report.html", page_html(title, blocks))
    atomic_write_text(Path(out_dir) / "report.md", page_markdown(title, blocks))


def new_figure(nrows=1, ncols=1, figsize=(6, 4), squeeze=True):
    """A ``matplotlib.figure.Figure`` and its axes (no pyplot, no backend selected).

    The constrained layout places labels while the figure is drawn for
    saving, in that one pass: ``tight_layout`` plus ``bbox_inches="tight"``
    laid every text out three times, most of a report's seconds (issue 19).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=squeeze)


def save_figure(fig, folder, name):
    """Save ``fig`` as ``folder/NAME.png`` at :data:`DPI`; the path."""
    path = Path(folder) / f"{name}.png"
    fig.savefig(path, dpi=DPI)
    return path


def figures_folder(out_dir):
    """The page's ``figures/`` folder in ``out_dir``, emptied (figures of an earlier page go)."""
    folder = Path(out_dir) / FIGURES
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    return folder
