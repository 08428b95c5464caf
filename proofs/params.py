"""Validation of parameter dicts and variant dicts.

A parameter dict follows docs/interfaces.md: ASCII paper symbols, floats for
scalars, lists of length ``n_followers`` for per-follower values.  Keys that
``proofs`` does not use (differentiator gains, disturbance model, ...) are
ignored.  Only the *shape* of the input is refused here (missing key, not a
number, wrong list length); whether a value satisfies the paper's conditions
is the business of :mod:`proofs.conditions`, which reports it as a failed
condition instead of an error.
"""
import math

import numpy as np

from formation_model import constants as _constants

__all__ = ["ParameterError", "REQUIRED_SCALARS", "REQUIRED_FOLLOWER",
           "OPTIONAL_FOLLOWER", "VARIANTS", "DEFAULT_VARIANTS",
           "validate", "validate_variants"]


class ParameterError(ValueError):
    """A parameter or variant dict that cannot be checked.

    The message names the field, the value and the rule it breaks.
    """

    def __init__(self, field, value, rule):
        self.field, self.value, self.rule = field, value, rule
        super().__init__(f"parameter {field!r} = {value!r}: {rule}")


REQUIRED_SCALARS = ("d_min", "d_max", "v_L_max", "omega_L_max", "v_max",
                    "omega_max", "K_f", "rho_f", "rho_1", "rho_rdv", "K_rdv",
                    "kappa", "rho_2", "k", "eta_bar")
REQUIRED_FOLLOWER = ("delta", "lambda", "Lambda", "delta_tilde")
#: ``Delta`` defaults to ``delta + v_L_max*T_f_bar`` (after eq. 12)
OPTIONAL_FOLLOWER = ("Delta",)

#: variant key -> allowed values: the one table of the model and the proofs,
#: in the bottom module both import (formation_model/constants.py,
#: docs/design.md §1).  ``rendezvous_omega`` also accepts ``'corrected'``, the
#: law under which Lemma 2's orientation inequality can be proven (see
#: :mod:`proofs.lemmas`).
VARIANTS = _constants.VARIANTS
#: the readings of the built-in ``paper`` scenario (formation_model/paper.py),
#: so that ``check(params)`` without variants checks what the simulator runs;
#: used for keys missing from a variants dict and recorded in every result,
#: so the choice is never silent.  ``proofs`` imports nothing of
#: ``formation_model`` but its constants (docs/design.md §1):
#: tests/proofs/test_twins.py holds this table equal to the paper scenario's.
DEFAULT_VARIANTS = {"denominator": "literal", "rendezvous_omega": "eq14",
                    "eta_v": "bound", "avoidance_exit": "corrected"}


def _number(field, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(field, value, "must be a real number")
    value = float(value)
    if not math.isfinite(value):
        raise ParameterError(field, value, "must be finite")
    return value


def _count(field, value, minimum):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer, float)) \
            or float(value) != int(value) or int(value) < minimum:
        raise ParameterError(field, value, f"must be an integer >= {minimum}")
    return int(value)


def validate(params):
    """Check the shape of a parameter dict and return a normalised copy.

    Parameters
    ----------
    params : dict
        Scenario parameters (docs/interfaces.md).  Required: ``n_followers``,
        ``n_obstacles``, the scalars of :data:`REQUIRED_SCALARS` and the lists
        of :data:`REQUIRED_FOLLOWER`; optional ``Delta`` (list), ``delta_min``
        and ``delta_max`` (default: section 4's ``0.7`` and ``0.9 + 0.1 N``
        with ``N = n_followers + 1`` robots).

    Returns
    -------
    dict
        Floats for scalars, ``numpy`` arrays of shape ``(n_followers,)`` for
        per-follower values, ints for the counts; ``"defaults"`` lists the keys
        that were filled in.

    Raises
    ------
    ParameterError
        Missing key, non-numeric or non-finite value, wrong list length.
    """
    if not isinstance(params, dict):
        raise ParameterError("params", type(params).__name__, "must be a dict")
    out = {"defaults": []}
    for key, minimum in (("n_followers", 1), ("n_obstacles", 0)):
        if key not in params:
            raise ParameterError(key, None, "is required")
        out[key] = _count(key, params[key], minimum)
    n = out["n_followers"]
    for key in REQUIRED_SCALARS:
        if key not in params:
            raise ParameterError(key, None, "is required")
        out[key] = _number(key, params[key])
    defaults = {"delta_min": 0.7, "delta_max": 0.9 + 0.1 * (n + 1)}
    for key, value in defaults.items():
        if key in params:
            out[key] = _number(key, params[key])
        else:
            out[key] = value
            out["defaults"].append(key)
    for key in REQUIRED_FOLLOWER + OPTIONAL_FOLLOWER:
        if key not in params:
            if key in REQUIRED_FOLLOWER:
                raise ParameterError(key, None, "is required (a list, one value per follower)")
            continue
        value = params[key]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            raise ParameterError(key, value, f"must be a list of {n} values (one per follower)")
        try:
            items = list(value)
        except TypeError:
            raise ParameterError(key, value, f"must be a list of {n} values") from None
        if len(items) != n:
            raise ParameterError(key, value, f"must have n_followers = {n} values, has {len(items)}")
        out[key] = np.array([_number(f"{key}[{i}]", v) for i, v in enumerate(items)])
    return out


def validate_variants(variants):
    """Check a variants dict and complete it with :data:`DEFAULT_VARIANTS` (the paper scenario's).

    Parameters
    ----------
    variants : dict or None
        Keys and values of :data:`VARIANTS`.

    Returns
    -------
    dict
        All four keys.

    Raises
    ------
    ParameterError
        Unknown key or value.
    """
    variants = {} if variants is None else variants
    if not isinstance(variants, dict):
        raise ParameterError("variants", type(variants).__name__, "must be a dict")
    out = dict(DEFAULT_VARIANTS)
    for key, value in variants.items():
        if key not in VARIANTS:
            raise ParameterError(f"variants.{key}", value,
                                 f"unknown variant key; known: {sorted(VARIANTS)}")
        if value not in VARIANTS[key]:
            raise ParameterError(f"variants.{key}", value,
                                 f"must be one of {list(VARIANTS[key])}")
        out[key] = value
    return out
