"""The README's table of bounds is the registry's (one copy of each table)."""

from pathlib import Path

from reports import registry

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_bounds_table_is_the_registry():
    assert registry.markdown_table() in README.read_text(encoding="utf-8")
