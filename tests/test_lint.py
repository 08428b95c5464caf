"""The repository passes ``ruff check`` with the configuration of pyproject.toml (issue 18).

The rules, the line length and each ignored rule's reason are in
``[tool.ruff]`` of pyproject.toml. ruff is run as ``python -m ruff`` of this
interpreter, from the repository root, without its cache (the test writes
nothing into the tree).
"""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(importlib.util.find_spec("ruff") is None,
                                reason="ruff is not installed (pip install -e '.[test]')")


def ruff(*args, stdin=None):
    return subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", *args], cwd=ROOT,
                          input=stdin, capture_output=True, text=True, timeout=120)


def test_the_repository_is_clean():
    res = ruff("--output-format", "concise", ".")
    assert res.returncode == 0, res.stdout + res.stderr


def test_the_configuration_finds_violations():
    # Guard against a configuration that selects nothing or a ruff that reads
    # another file: one violation of each selected family, seen through the
    # project's pyproject.toml (ruff resolves it from the stdin file name).
    bad = ("import os\n"                                   # F401 unused import
           "def f(x=[]):\n"                                # B006 mutable default
           "    return x == None  \n"                      # E711, W291
           f"y = '{'a' * 120}'\n")                         # E501 beyond line-length 120
    res = ruff("--output-format", "concise", "--stdin-filename", "formation_model/probe.py", "-", stdin=bad)
    assert res.returncode == 1, res.stdout + res.stderr
    found = {code for code in ("F401", "B006", "E711", "W291", "E501") if f" {code} " in res.stdout}
    assert found == {"F401", "B006", "E711", "W291", "E501"}, res.stdout
    # 120 characters is allowed, as the configuration says.
    assert ruff("--stdin-filename", "formation_model/probe.py", "-",
                stdin=f"y = '{'a' * 114}'\n").returncode == 0
