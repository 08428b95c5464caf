"""The dependency direction of docs/design.md §1, enforced from the imports.

``hybrid`` imports none of the project's packages; ``formation_model`` and
``proofs`` import ``hybrid`` only, except that ``proofs`` imports
``formation_model.constants``, the bottom module of the definitions both share
(the variants table, ``T_f_bar``, ``Delta_i``, the denominator, ``rho_0``);
``reports`` imports those three;
``campaigns`` those four; ``formation`` (the command line) may import all.
Every ``import``/``from ... import`` statement counts, including those inside
functions (a lazy import is still a dependency: it is how the old
``formation_model -> reports -> formation_model`` cycle hid).
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Package -> the project packages it may import (besides itself).
ALLOWED = {
    "hybrid": set(),
    "formation_model": {"hybrid"},
    "proofs": {"hybrid"},
    "reports": {"hybrid", "formation_model", "proofs"},
    "campaigns": {"hybrid", "formation_model", "proofs", "reports"},
    "formation": {"hybrid", "formation_model", "proofs", "reports", "campaigns"},
}
PACKAGES = set(ALLOWED)
#: Package -> single modules of other packages it may import besides `ALLOWED`.
ALLOWED_MODULES = {"proofs": {"formation_model.constants"}}
_EXCEPTIONS = set().union(*ALLOWED_MODULES.values())


def imported_packages(source: str) -> list[tuple[int, str]]:
    """``(line, target)`` of every absolute import of a project package in ``source``.

    ``target`` is the top-level package, or the module itself when it is one
    of the `ALLOWED_MODULES` exceptions (``from formation_model import
    constants`` names it too). Relative imports (``from . import x``) stay
    inside the importing package and are not returned.
    """
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            full = [f"{node.module}.{alias.name}" for alias in node.names]
            names = [n if n in _EXCEPTIONS else node.module for n in full]
        else:
            continue
        found += [(node.lineno, name if name in _EXCEPTIONS else name.split(".")[0]) for name in names
                  if name.split(".")[0] in PACKAGES]
    return found


def violations(source: str, package: str) -> list[str]:
    """The imports in ``source`` (a module of ``package``) that break `ALLOWED`."""
    return [f"line {line}: {package} imports {target}" for line, target in imported_packages(source)
            if target.split(".")[0] != package and target.split(".")[0] not in ALLOWED[package]
            and target not in ALLOWED_MODULES.get(package, ())]


def _modules():
    for package in sorted(PACKAGES):
        for path in sorted((ROOT / package).rglob("*.py")):
            yield package, path


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_every_layer_is_a_package(package):
    # A renamed or missing package would otherwise pass unchecked.
    assert (ROOT / package / "__init__.py").is_file()


def test_imports_follow_the_dependency_direction():
    bad = [f"{path.relative_to(ROOT)} {v}" for package, path in _modules()
           for v in violations(path.read_text(encoding="utf-8"), package)]
    assert not bad, "\n".join(bad)


def test_the_checker_sees_modules():
    # Guard against a checker that passes because it found nothing to check.
    counted = {p: 0 for p in PACKAGES}
    for package, _ in _modules():
        counted[package] += 1
    assert all(counted[p] >= 3 for p in PACKAGES), counted


def test_the_checker_fails_on_a_violation():
    # Exactly the cycle of issue 8: formation_model importing reports, lazily.
    lazy = "import numpy\n\ndef main():\n    from reports.build import build_report\n    return build_report\n"
    assert violations(lazy, "formation_model") == ["line 4: formation_model imports reports"]
    assert violations("import hybrid.trace as t\n", "hybrid") == []  # itself
    assert violations("import proofs.check\n", "hybrid") == ["line 1: hybrid imports proofs"]
    assert violations("from formation.cli import main\n", "campaigns") == ["line 1: campaigns imports formation"]
    # formation_model is not "formation", and relative imports stay inside.
    assert violations("from formation_model import scenario\nfrom . import x\nfrom ..y import z\n",
                      "reports") == []
    assert violations("import formation\n", "formation_model") == ["line 1: formation_model imports formation"]
    # proofs may import the shared constants, and nothing else of formation_model
    assert violations("from formation_model import constants\nimport formation_model.constants\n", "proofs") == []
    assert violations("from formation_model import constants, scenario\n", "proofs") == \
        ["line 1: proofs imports formation_model"]
    assert violations("from formation_model.scenario import load\n", "proofs") == \
        ["line 1: proofs imports formation_model"]
