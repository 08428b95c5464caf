"""Campaign reports write their tables through the reports' one table writer.

A cell holding ``|`` (an STL formula ``always(a >= 0 | b >= 0)``, say) or a
newline broke the campaign report's own Markdown tables: a row with more
columns than its header. Counted here from the written file.
"""

from campaigns import report


def _columns(line):
    # split on the pipes that are not escaped
    cells, cur, esc = [], "", False
    for ch in line.strip()[1:-1]:
        if ch == "|" and not esc:
            cells.append(cur)
            cur = ""
        else:
            cur += ch
        esc = ch == "\\"
    return cells + [cur]


def test_a_cell_with_a_pipe_keeps_the_row_width(tmp_path):
    rows = [["always(a >= 0 | b >= 0)", "0.5"], ["two\nlines", "<b>"]]
    report.write_campaign_page(tmp_path, "t", ["intro"], [], [("specs", ["spec", "value"], rows)])
    md = (tmp_path / "report.md").read_text().splitlines()
    table = [ln for ln in md if ln.startswith("|") and not ln.startswith("|---")]
    assert len(table) == 3                       # header and two rows, each on one line
    assert all(len(_columns(ln)) == 2 for ln in table)
    html = (tmp_path / "report.html").read_text()
    assert "&lt;b&gt;" in html and "<b>" not in html
