"""docs/interfaces.md states the code's signatures and defaults (issue 8: it had drifted).

Every call written in a code block of the page as ``package.name(arg=value, ...)``
whose object can be imported is compared with :func:`inspect.signature`: each
documented keyword must be a parameter of the object. A call written as a
statement of its own is a signature: its defaults written as Python literals
(``1e-9``, ``"RK45"``, ``None``, ``()``, ``inf``) must equal the code's. A call
assigned to a name (``rep = hybrid.analyze_switching(trace, dwell=0.05)``) is a
usage example: only its keywords are checked.
"""

import ast
import dataclasses
import importlib
import inspect
import math
import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "interfaces.md"
#: Short names the page uses for modules (``scenario.validate_record(...)``).
ALIASES = {"scenario": "formation_model.scenario", "matrix": "reports.matrix",
           "registry": "reports.registry"}
#: Calls that must be found and checked: a checker that finds nothing passes trivially.
REQUIRED = {"hybrid.Continuous", "hybrid.Sampled", "hybrid.simulate", "hybrid.simulate_batch",
            "hybrid.Edge", "hybrid.Automaton", "hybrid.System", "hybrid.below"}
CALL = re.compile(r"^(\w+ = )?([a-z_]+(?:\.[A-Za-z_]+)+)\(")


def _code_blocks(text):
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def _calls(block):
    """(dotted name, argument text, is an example) of each documented call, across continuation lines."""
    lines = block.splitlines()
    for i, line in enumerate(lines):
        m = CALL.match(line)
        if not m:
            continue
        text, depth = "", 0
        for cont in lines[i:]:
            code = cont.split("#", 1)[0]
            text += code
            depth += code.count("(") - code.count(")")
            if depth <= 0:
                break
        yield m.group(2), text[m.end():text.rfind(")")] if ")" in text else "", m.group(1) is not None


def _resolve(dotted):
    parts = dotted.split(".")
    parts[0] = ALIASES.get(parts[0], parts[0])
    path = ".".join(parts).split(".")
    for cut in range(len(path) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(path[:cut]))
        except ImportError:
            continue
        try:
            for name in path[cut:]:
                obj = getattr(obj, name)
        except AttributeError:
            return None
        return obj
    return None


def _documented_keywords(args):
    """``name -> literal value`` (or the text when not a literal) of ``name=value`` arguments."""
    out = {}
    for m in re.finditer(r"(\w+)=([^,=]+?(?:\([^()]*\))?)(?=,\s*\w+=|,?\s*$|,\s*$)", args.strip()):
        name, value = m.group(1), m.group(2).strip()
        try:
            out[name] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            out[name] = math.inf if value == "inf" else value
    return out


def _checked_calls():
    for block in _code_blocks(DOC.read_text(encoding="utf-8")):
        for dotted, args, example in _calls(block):
            obj = _resolve(dotted)
            if obj is not None and callable(obj):
                yield dotted, obj, _documented_keywords(args), example


def test_the_checker_finds_the_required_calls():
    assert REQUIRED <= {dotted for dotted, _, _, _ in _checked_calls()}


def _default(obj, name, param):
    """The parameter's default; a dataclass field's ``default_factory()`` for ``<factory>``."""
    if dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            if f.name == name and f.default_factory is not dataclasses.MISSING:
                return f.default_factory()
    return param.default


@pytest.mark.parametrize("dotted,obj,documented,example", list(_checked_calls()),
                         ids=lambda v: v if isinstance(v, str) else "")
def test_documented_defaults_equal_the_signature(dotted, obj, documented, example):
    params = inspect.signature(obj).parameters
    for name, value in documented.items():
        assert name in params, f"{dotted}: documented keyword {name!r} is not a parameter"
        if example:
            continue
        default = _default(obj, name, params[name])
        if isinstance(value, str) and not isinstance(default, str):
            continue  # an expression such as sem.ts, not a literal default
        if default is inspect.Parameter.empty:
            continue  # a documented example value of a required argument
        assert default == value, f"{dotted}: {name} documented {value!r}, code {default!r}"
