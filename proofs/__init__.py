"""The paper's bounds, envelopes, admissibility conditions and lemma checks.

``proofs`` takes parameter dicts (docs/interfaces.md) and numpy arrays; it
never simulates.

>>> import proofs
>>> res = proofs.check(params, variants)          # doctest: +SKIP
>>> res.derived["T_f_bar"], res.failed, res.to_json()  # doctest: +SKIP

Modules: :mod:`~proofs.bounds` (derived quantities), :mod:`~proofs.envelopes`
(time envelopes with numeric twins), :mod:`~proofs.conditions`
(admissibility), :mod:`~proofs.lemmas` and :mod:`~proofs.decide` (lemma
inequalities, proof or counterexample), :mod:`~proofs.feasibility` (joint
feasibility), :mod:`~proofs.check` (entry point; the command line is
``formation check``, in the top package :mod:`formation`).

References
----------
M. Guerra, D. Efimov, G. Zheng, W. Perruquetti, "Robust Decentralized
Supervisory Control in a Leader-Follower Configuration with Obstacle
Avoidance", IFAC MICNON 2015, hal-01162686.
"""
from __future__ import annotations

import hashlib
import importlib
import os
import pickle
import sys
import types
from pathlib import Path

__all__ = ["check", "CheckResult", "Condition", "LemmaResult", "margins_grid", "derived",
           "ParameterError", "VARIANTS", "DEFAULT_VARIANTS", "bounds", "envelopes",
           "conditions", "lemmas", "feasibility"]

# The submodules import sympy and scipy (about 2 s): they load on first use
# (PEP 562), so that ``formation --help`` and the parameter errors of the
# command line do not pay for them (issue 19).
_LAZY = {"CheckResult": "check", "derived": "check", "margins_grid": "check", "Condition": "conditions",
         "LemmaResult": "lemmas", "ParameterError": "params", "VARIANTS": "params",
         "DEFAULT_VARIANTS": "params"}
_SUBMODULES = ("bounds", "conditions", "envelopes", "feasibility", "lemmas")

#: Environment variable naming the folder of cached check results (default
#: ``$XDG_CACHE_HOME/formation-hybrid`` or ``~/.cache/formation-hybrid``);
#: ``FORMATION_CACHE_DIR=""`` turns the cache off.
CACHE_ENV = "FORMATION_CACHE_DIR"


def __getattr__(name):
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def check(params, variants=None, *, lemmas=True, feasibility=True):
    """:func:`proofs.check.check`, its lemma and feasibility results cached on disk.

    The lemma checks and the joint-feasibility search take seconds and are
    constants of their inputs: the result is stored once per key, the
    SHA-256 of the sources of this package, the versions of numpy, scipy and
    sympy, and the canonical JSON of ``params``, ``variants`` and the flags,
    in the folder of :data:`CACHE_ENV`. A result that cannot be read
    (another layout, a truncated file) is computed again; a folder that
    cannot be written leaves the result uncached. Without lemmas or
    feasibility (about 1 ms, what campaigns call per run) nothing is cached.

    Parameters and return value as :func:`proofs.check.check`.
    """
    from .check import check as _check

    if not (lemmas or feasibility):
        return _check(params, variants, lemmas=False, feasibility=False)
    path = _cache_path(params, variants, lemmas, feasibility)
    if path is not None:
        try:
            with open(path, "rb") as fh:
                return pickle.load(fh)
        except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ImportError, TypeError, ValueError):
            pass
    res = _check(params, variants, lemmas=lemmas, feasibility=feasibility)
    if path is not None:
        try:
            from hybrid.atomic import atomic_write_bytes

            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(path, pickle.dumps(res, protocol=pickle.HIGHEST_PROTOCOL))
        except (OSError, pickle.PicklingError, TypeError, AttributeError):
            pass
    return res


def _cache_dir():
    """The cache folder, or None when :data:`CACHE_ENV` is set empty."""
    env = os.environ.get(CACHE_ENV)
    if env is not None:
        return Path(env) if env else None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "formation-hybrid"


def _cache_path(params, variants, lemmas, feasibility):
    """File of the cached result of these inputs (None: not cacheable, or the cache is off)."""
    folder = _cache_dir()
    if folder is None:
        return None
    import numpy
    import scipy
    import sympy

    from hybrid.jsonio import dumps, to_jsonable

    try:
        inputs = dumps(to_jsonable({"params": params, "variants": variants, "lemmas": bool(lemmas),
                                    "feasibility": bool(feasibility)}), indent=None, sort_keys=True)
    except (TypeError, ValueError):
        return None          # not JSON-able: validation will name the field
    h = hashlib.sha256()
    for src in sorted(Path(__file__).parent.glob("*.py")):
        h.update(src.name.encode() + b"\0" + src.read_bytes())
    h.update(f"{sys.version_info[:2]} {numpy.__version__} {scipy.__version__} {sympy.__version__}".encode())
    h.update(inputs.encode())
    return folder / f"check-{h.hexdigest()}.pickle"


class _Package(types.ModuleType):
    """The package, whose ``check`` stays the function above: importing the
    submodule ``proofs.check`` (``from proofs.check import ...``) would
    otherwise bind the attribute to the module."""

    def __setattr__(self, name, value):
        if name == "check" and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
