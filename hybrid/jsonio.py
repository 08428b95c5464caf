"""The project's one JSON policy: plain JSON types, never invalid JSON.

Every JSON document the project writes (trace metadata, run summaries,
``formation check --json``, ``verdicts.json``, campaign files) is converted by
`to_jsonable` and serialized by `dumps`, so that there is one rule for the
values JSON cannot hold:

- numpy scalars and arrays become ``bool``/``int``/``float`` and lists;
- **a non-finite float (``nan``, ``inf``, ``-inf``) becomes ``null``**; a
  caller that must tell which values were replaced passes a list as
  ``nonfinite`` and receives their JSON paths (``"margins/3"``), which a
  document can publish as a flag next to the values;
- dataclasses and objects with ``to_dict()`` become dicts; sympy numbers
  become floats; any other object becomes ``{"__repr__": repr(obj)}`` so a
  document still names every input that made it, without pretending to be
  loadable.

`dumps` always passes ``allow_nan=False``: should anything non-finite slip
past the conversion, serialization fails loudly instead of writing
``NaN``/``Infinity`` tokens that strict readers reject.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, is_dataclass
from typing import Any

import numpy as np

__all__ = ["to_jsonable", "dumps", "canonical_key"]


def to_jsonable(obj: Any, nonfinite: list | None = None, _path: str = "") -> Any:
    """Convert ``obj`` to JSON types under the project's policy.

    Parameters
    ----------
    obj : object
        Nested dicts, lists, tuples, numpy arrays and scalars, dataclasses,
        objects with ``to_dict()``, sympy numbers.
    nonfinite : list, optional
        If given, the JSON path (keys and indices joined by ``/``) of every
        non-finite float replaced by ``None`` is appended to it.

    Returns
    -------
    object
        Made only of ``dict`` (string keys), ``list``, ``str``, ``int``,
        ``float`` (finite), ``bool`` and ``None``.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _float(float(obj), nonfinite, _path)
    if isinstance(obj, np.ndarray):
        obj = obj.tolist()
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v, nonfinite, f"{_path}/{k}" if _path else str(k))
                for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v, nonfinite, f"{_path}/{i}" if _path else str(i))
                for i, v in enumerate(obj)]
    if is_dataclass(obj) and not isinstance(obj, type):
        return to_jsonable(asdict(obj), nonfinite, _path)
    if hasattr(obj, "to_dict"):
        return to_jsonable(obj.to_dict(), nonfinite, _path)
    if not callable(obj):
        try:
            value = float(obj)  # sympy numbers and other numeric types
        except (TypeError, ValueError):
            pass
        else:
            return _float(value, nonfinite, _path)
    return {"__repr__": repr(obj)}


def _float(value: float, nonfinite: list | None, path: str):
    if math.isfinite(value):
        return value
    if nonfinite is not None:
        nonfinite.append(path)
    return None


def dumps(obj: Any, *, indent: int | None = 2, sort_keys: bool = False, nonfinite: list | None = None) -> str:
    """Serialize ``obj`` after `to_jsonable` (``allow_nan=False``).

    Parameters
    ----------
    obj : object
    indent : int or None
        As `json.dumps`.
    sort_keys : bool
        As `json.dumps`.
    nonfinite : list, optional
        Receives the paths of replaced non-finite values (see `to_jsonable`).

    Returns
    -------
    str
        Valid JSON (RFC 8259), without a trailing newline.
    """
    return json.dumps(to_jsonable(obj, nonfinite), indent=indent, sort_keys=sort_keys, allow_nan=False)


def canonical_key(obj: Any) -> str:
    """SHA-256 (hex) of the canonical JSON of ``obj``: `to_jsonable`, sorted
    keys, no whitespace. The name of a campaign's store: two specs that
    serialise alike share it."""
    text = json.dumps(to_jsonable(obj), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()
