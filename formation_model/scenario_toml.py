"""Scenario files: reading TOML into the raw schema, and writing a raw schema as TOML.

:func:`read` gives the raw dict of a file (or a :class:`ScenarioError`
naming the file and why it cannot be read); :func:`toml_text` writes a raw
dict back, every float by ``repr`` so that reading the text gives the same
numbers. Validation is :mod:`formation_model.scenario`'s.
"""

import json
import math
import tomllib
from pathlib import Path

from .scenario_checks import ScenarioError

__all__ = ["read", "toml_text"]


def read(source):
    """The raw scenario dict of a TOML file, named after the file when it names itself not.

    Parameters
    ----------
    source : str or path-like

    Returns
    -------
    dict

    Raises
    ------
    ScenarioError
        ``scenario``: missing, a folder, not UTF-8, not TOML or unreadable.
    """
    path = Path(source)
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except FileNotFoundError:
        raise ScenarioError("scenario", str(source), "must be 'paper' or an existing TOML file") from None
    except IsADirectoryError:
        raise ScenarioError("scenario", str(source), "is a folder; give 'paper' or a TOML file") from None
    except UnicodeDecodeError:
        raise ScenarioError("scenario", str(source), "is not a TOML file (not UTF-8 text)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError("scenario", str(source), f"is not valid TOML: {exc}") from None
    except OSError as exc:
        raise ScenarioError("scenario", str(source), f"cannot be read: {exc.strerror or exc}") from None
    raw.setdefault("name", path.stem)
    return raw


def _toml_value(value, nonfinite=False):
    """One TOML value: finite floats by ``repr`` (shortest round-trip), strings as basic strings;
    NaN and infinities as TOML's ``nan``/``inf`` only when ``nonfinite``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            if not nonfinite:
                raise ValueError(f"cannot write the non-finite number {value!r} in a scenario")
            return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
        return repr(value)
    if isinstance(value, str):
        # A JSON string without \u escapes of astral characters is a valid TOML basic string.
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v, nonfinite) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as TOML")


def toml_text(raw, header=None, *, nonfinite=False):
    """TOML text of a raw scenario dict: its dict values as tables (one level deep).

    Parameters
    ----------
    raw : dict
        The TOML schema of a scenario file; not validated, so that tests can
        write what the loader must refuse.
    header : str, optional
        A comment line put first.
    nonfinite : bool
        Write NaN and infinities as TOML's ``nan``/``inf`` (they are refused
        by the loader) instead of raising ``ValueError``.

    Returns
    -------
    str
    """
    lines = [] if header is None else [f"# {header}"]
    tables = []
    for key, value in raw.items():
        if isinstance(value, dict):
            tables.append((key, value))
        else:
            lines.append(f"{key} = {_toml_value(value, nonfinite)}")
    for key, table in tables:
        lines.append(f"\n[{key}]")
        lines.extend(f"{k} = {_toml_value(v, nonfinite)}" for k, v in table.items())
    return "\n".join(lines) + "\n"
