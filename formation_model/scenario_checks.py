"""The error of an invalid scenario and the checks that raise it.

Every check names the field, the value found and the rule it breaks
(:class:`ScenarioError`), before any work starts; the schema
(:mod:`formation_model.scenario`), the placement rules
(:mod:`formation_model.placement`) and the TOML reader
(:mod:`formation_model.scenario_toml`) all raise through these.
"""

import math

import numpy as np

__all__ = ["ScenarioError", "RULE_RTOL"]

#: Relative tolerance of the ordering rules (``a <= b``): decimal inputs such as
#: ``chi = 0.2, rand_amp = 0.1, d_max = 0.3`` meet their rule exactly, but
#: ``0.2 + 0.1 > 0.3`` in binary floating point by one ulp (2e-16 relative);
#: 1e-12 is far above a few ulps of round-off and far below any physical
#: significance of the parameters.
RULE_RTOL = 1e-12


class ScenarioError(ValueError):
    """An invalid scenario.

    Attributes
    ----------
    field : str
        Dotted name of the offending entry (``params.lambda``).
    value : object
        The value found.
    rule : str
        The rule it breaks.
    """

    def __init__(self, field, value, rule):
        self.field, self.value, self.rule = field, value, rule
        super().__init__(f"{field} = {value!r}: {rule}")


def _number(fieldname, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(fieldname, value, "must be a number")
    value = float(value)
    if not math.isfinite(value):
        raise ScenarioError(fieldname, value, "must be finite")
    return value


def _array(fieldname, value, cols):
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ScenarioError(fieldname, value, f"must be a list of [{cols} numbers] rows") from None
    if arr.size == 0:
        return arr.reshape(0, cols)
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise ScenarioError(fieldname, value, f"must be a list of rows of {cols} numbers")
    if not np.all(np.isfinite(arr)):
        raise ScenarioError(fieldname, value, "must be finite")
    return arr


def _require(cond, fieldname, value, rule):
    if not cond:
        raise ScenarioError(fieldname, value, rule)


def _le(a, b):
    """``a <= b`` up to :data:`RULE_RTOL` (a value that meets a rule exactly in decimal passes)."""
    return a <= b + RULE_RTOL * max(abs(a), abs(b))


def _unknown_keys(prefix, table, known):
    """Refuse every unknown key of ``table`` at once, naming each."""
    bad = [key for key in table if key not in known]
    if bad:
        raise ScenarioError(", ".join(prefix + str(key) for key in bad),
                            {key: table[key] for key in bad} if len(bad) > 1 else table[bad[0]],
                            f"unknown key{'s' if len(bad) > 1 else ''}; known: {', '.join(known)}")
