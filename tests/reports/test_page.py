"""reports.page: one page description, rendered as Markdown and as self-contained HTML."""

from reports.page import Bullets, Image, page_html, page_markdown, text_table, write_page

PNG = b"\x89PNG\r\n\x1a\n fake"


def _blocks(tmp_path):
    (tmp_path / "figures").mkdir()
    fig = tmp_path / "figures" / "levels.png"
    fig.write_bytes(PNG)
    return [Image(fig), "A <paragraph> | with a pipe.", Bullets(("one", "two")),
            text_table("Levels", ["level", "p"], [[1, 0.5], ["a|b", None]]), text_table("", ["x"], [[2]])]


def test_markdown_blocks_in_order(tmp_path):
    md = page_markdown("Rare event: `paper`", _blocks(tmp_path))
    assert md.splitlines() == ["# Rare event: `paper`", "", "![levels](figures/levels.png)", "",
                               "A <paragraph> | with a pipe.", "", "- one", "- two", "", "## Levels", "",
                               "| level | p |", "|---|---|", "| 1 | 0.5 |", "| a\\|b | None |", "",
                               "| x |", "|---|", "| 2 |"]


def test_html_is_self_contained_and_escaped(tmp_path):
    page = page_html("A & B", _blocks(tmp_path))
    assert page.startswith("<!doctype html>") and "<title>A &amp; B</title>" in page
    assert 'src="data:image/png;base64,iVBORw0KGgog' in page and "figures/" not in page
    assert "<p>A &lt;paragraph&gt; | with a pipe.</p>" in page and "<ul><li>one</li><li>two</li></ul>" in page
    assert "<h2>Levels</h2>" in page and page.count("<h2>") == 1  # the untitled table has no heading


def test_write_page_writes_both_forms(tmp_path):
    blocks = _blocks(tmp_path)
    write_page(tmp_path, "T", blocks)
    assert (tmp_path / "report.md").read_text() == page_markdown("T", blocks)
    assert (tmp_path / "report.html").read_text() == page_html("T", blocks)
    assert Image(tmp_path / "x.png", "alt text").text == "alt text"
