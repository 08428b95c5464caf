"""The ``verdicts.json`` document: its schema, its validation and its writer.

Schema (version 1).  Keys marked * are required; the others are optional and
have the type given when present.  ``null`` stands for "no value" (a bound
that never applied, a time that does not exist); non-finite floats never
appear.

=====================  ===============================================
key                    type and meaning
=====================  ===============================================
``schema_version`` *   int, ``1``
``scenario`` *         str, scenario name or TOML path
``semantics`` *        str, ``"continuous"`` or ``"sampled"``
``variants`` *         object, variant key -> chosen reading
``status`` *           str, run status (``finished``, ``zeno``,
                       ``instantaneous_loop``, ``solver_failed``,
                       ``non_finite``, or ``simulation_error`` when the
                       simulation raised before producing a trace)
``message``            str, the run's status message
``admissible`` *       bool or null, every admissibility condition holds
``admissibility`` *    array of objects ``{"id"*: str, "equation"*: str,
                       "holds"*: bool, "margin"*: number|null,
                       "meaning": str, "value", "bound", "detail": str}``
``lemmas`` *           array of objects ``{"id"*: str, "equation"*: str,
                       "holds"*: bool, "argument", "counterexample",
                       "violation"}``
``derived``            object, derived quantities (``T_f_bar`` ...)
``feasibility``        object, joint feasibility of the conditions:
                       ``{"feasible": bool, "contradictions": array,
                       "example": object|null, "method": str, ...}``
``bounds`` *           array of objects ``{"id"*: str, "equation"*: str,
                       "robot"*: str|null, "holds"*: bool|null,
                       "margin"*: number|null,
                       "first_violation_t"*: number|null,
                       "applies_from"*: number|null,
                       "applies_to"*: number|null, "worst_t", "n_checked",
                       "kind" (``trace``, ``deadline``, ``parameter``),
                       "atol", "meaning", "detail"}``
``zeno`` *             object, ``{"accumulation_time"*: number|null,
                       "agents"*: object, "candidates": array, ...}``
``summary``            object, run summary (duration, minimum separation...)
``provenance``         object, ``hybrid.provenance.provenance()``: package,
                       version, commit, Python, platform, libraries
``ensemble``           object or null, the campaign evidence the report
                       was given: ``{"runs"*: int, "confidence"*: number,
                       "verdicts"*: array of ``{"id", "robot", "holds",
                       "runs", "fraction", "ci"}`` (and ``applicable``:
                       ``fraction = holds / applicable``, null with
                       ``ci`` when ``applicable`` is 0), "stopping"}``
=====================  ===============================================

A bound's ``holds`` is ``null`` exactly when it never applied; then its
``margin`` is ``null`` too, and ``first_violation_t`` is ``null`` whenever
``holds`` is not ``false``.
"""

from __future__ import annotations

import math
from numbers import Real
from pathlib import Path
from typing import Any

from hybrid.atomic import atomic_write_json

__all__ = ["SCHEMA_VERSION", "VerdictsSchemaError", "validate_verdicts", "write_verdicts"]

SCHEMA_VERSION = 1

_TOP = {
    "schema_version": (int,),
    "scenario": (str,),
    "semantics": (str,),
    "variants": (dict,),
    "status": (str,),
    "admissible": (bool, type(None)),
    "admissibility": (list,),
    "lemmas": (list,),
    "bounds": (list,),
    "zeno": (dict,),
}
_OPTIONAL_TOP = {"message": (str,), "derived": (dict,), "summary": (dict,), "feasibility": (dict,),
                 "provenance": (dict,), "ensemble": (dict, type(None))}
_NUM = (Real, type(None))
_ITEMS = {
    "admissibility": {"id": (str,), "equation": (str,), "holds": (bool,), "margin": _NUM},
    "lemmas": {"id": (str,), "equation": (str,), "holds": (bool,)},
    "bounds": {
        "id": (str,),
        "equation": (str,),
        "robot": (str, type(None)),
        "holds": (bool, type(None)),
        "margin": _NUM,
        "first_violation_t": _NUM,
        "applies_from": _NUM,
        "applies_to": _NUM,
    },
}
_ENSEMBLE_VERDICT = {"id": (str,), "robot": (str, type(None)), "holds": (int,), "runs": (int,),
                     "fraction": _NUM, "ci": (list, type(None))}
_SEMANTICS = {"continuous", "sampled"}


class VerdictsSchemaError(ValueError):
    """A ``verdicts.json`` document does not follow the schema; the message names the path."""


def _check_type(path: str, value: Any, types: tuple) -> None:
    # bool is a subclass of int (and of numbers.Real): refuse it where a
    # number is required, and refuse numbers where a bool is required.
    if isinstance(value, bool) and bool not in types:
        raise VerdictsSchemaError(f"{path}: expected {_names(types)}, got bool")
    if not isinstance(value, types):
        raise VerdictsSchemaError(f"{path}: expected {_names(types)}, got {type(value).__name__}")
    if isinstance(value, float) and not math.isfinite(value):
        raise VerdictsSchemaError(f"{path}: non-finite number {value!r}")


def _names(types: tuple) -> str:
    return " or ".join("null" if t is type(None) else ("number" if t is Real else t.__name__) for t in types)


def validate_verdicts(doc: Any) -> None:
    """Check a ``verdicts.json`` document against the schema of this module.

    Parameters
    ----------
    doc : object
        The parsed JSON document.

    Raises
    ------
    VerdictsSchemaError
        At the first deviation, naming its path (e.g. ``bounds[3].margin``).
    """
    _check_type("$", doc, (dict,))
    for key, types in _TOP.items():
        if key not in doc:
            raise VerdictsSchemaError(f"$.{key}: missing")
        _check_type(f"$.{key}", doc[key], types)
    for key, types in _OPTIONAL_TOP.items():
        if key in doc:
            _check_type(f"$.{key}", doc[key], types)
    if doc["schema_version"] != SCHEMA_VERSION:
        raise VerdictsSchemaError(f"$.schema_version: {doc['schema_version']} is not {SCHEMA_VERSION}")
    if doc["semantics"] not in _SEMANTICS:
        raise VerdictsSchemaError(f"$.semantics: {doc['semantics']!r} is not one of {sorted(_SEMANTICS)}")
    for section, fields in _ITEMS.items():
        for i, item in enumerate(doc[section]):
            p = f"$.{section}[{i}]"
            _check_type(p, item, (dict,))
            for key, types in fields.items():
                if key not in item:
                    raise VerdictsSchemaError(f"{p}.{key}: missing")
                _check_type(f"{p}.{key}", item[key], types)
    for i, b in enumerate(doc["bounds"]):
        p = f"$.bounds[{i}]"
        if b["holds"] is None and b["margin"] is not None:
            raise VerdictsSchemaError(f"{p}: margin must be null when holds is null")
        if b["holds"] is not False and b["first_violation_t"] is not None:
            raise VerdictsSchemaError(f"{p}: first_violation_t must be null unless holds is false")
    ens = doc.get("ensemble")
    if ens is not None:
        for key, types in {"runs": (int,), "confidence": (Real,), "verdicts": (list,)}.items():
            if key not in ens:
                raise VerdictsSchemaError(f"$.ensemble.{key}: missing")
            _check_type(f"$.ensemble.{key}", ens[key], types)
        for i, v in enumerate(ens["verdicts"]):
            p = f"$.ensemble.verdicts[{i}]"
            _check_type(p, v, (dict,))
            for key, types in _ENSEMBLE_VERDICT.items():
                if key not in v:
                    raise VerdictsSchemaError(f"{p}.{key}: missing")
                _check_type(f"{p}.{key}", v[key], types)
            if "applicable" in v:
                _check_type(f"{p}.applicable", v["applicable"], (int,))
    z = doc["zeno"]
    for key, types in {"accumulation_time": _NUM, "agents": (dict,)}.items():
        if key not in z:
            raise VerdictsSchemaError(f"$.zeno.{key}: missing")
        _check_type(f"$.zeno.{key}", z[key], types)


def write_verdicts(path: str | Path, doc: dict) -> Path:
    """Validate ``doc`` and write it atomically as ``verdicts.json``.

    Parameters
    ----------
    path : str or pathlib.Path
        Destination file.
    doc : dict
        The document; see the module docstring for its schema.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    VerdictsSchemaError
        If the document does not follow the schema; nothing is written then.
    """
    validate_verdicts(doc)
    return atomic_write_json(path, doc)
