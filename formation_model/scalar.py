"""Scalar arithmetic with numpy's rules, and the switch that compiles it.

Every per-follower formula of the model is written once, as a function of
floats in the module of its concept (:func:`formation_model.following.u1`,
:func:`formation_model.robots.unicycle`, ...), decorated with
:func:`compiled`; the loops over runs and followers that call them are
:mod:`formation_model.kernels` (docs/design.md §8). With numba installed the
decorator compiles each function on first use (cached on disk); without it,
or with ``FORMATION_NUMBA=0`` in the environment, the functions run as plain
Python, with the same bits: the helpers here give plain Python numpy's
results where Python's own differ (IEEE division by zero instead of
``ZeroDivisionError``, NaN propagating through ``max``/``min``, ``sign``
of NaN), and the formulas use ``np.hypot`` (libm's ``hypot``, what numba
calls too; ``math.hypot`` is CPython's own and differs in the last bit).

No fused multiply-add: numba does not contract without ``fastmath``, so a
compiled formula does its operations in the written order, as Python does.
"""

import math
import os

import numpy as np

__all__ = ["ENABLED", "compiled", "maximum", "minimum", "divide", "sign", "FLOAT_MAX"]

try:  # pragma: no cover - depends on the installation
    if os.environ.get("FORMATION_NUMBA", "1") == "0":
        raise ImportError("disabled by FORMATION_NUMBA=0")
    from numba import njit
except ImportError:
    njit = None

#: Whether the formulas and kernels are compiled.
ENABLED = njit is not None
#: Largest finite double: what ``np.nan_to_num`` puts for ``+inf``.
FLOAT_MAX = float(np.finfo(float).max)


def compiled(fn):
    """``fn`` compiled by numba on first use and cached on disk, or ``fn`` itself without numba.

    ``error_model="numpy"``: IEEE division (``inf``, NaN) where a formula
    divides by zero, as numpy does. The plain function stays reachable as
    ``.py_func`` of the compiled one (tests run both).
    """
    if njit is None:
        return fn
    return njit(cache=True, nogil=True, error_model="numpy")(fn)


@compiled
def maximum(a, b):
    """``np.maximum`` of two floats: NaN propagates from either operand."""
    return a if (a >= b or a != a) else b


@compiled
def minimum(a, b):
    """``np.minimum`` of two floats: NaN propagates from either operand."""
    return a if (a <= b or a != a) else b


@compiled
def divide(a, b):
    """``a / b`` with IEEE rules: ``+-inf`` for a nonzero ``a`` over ``+-0``, NaN for ``0/0``.

    Plain Python raises ``ZeroDivisionError`` there; numpy and the compiled
    formulas do not. Used where a divisor is a state-dependent distance or
    speed that may be 0 (``z_1i``, ``d_ci``, ``|v_i|``)."""
    if b == 0.0:
        if a == 0.0 or a != a:
            # NaN made by the hardware (0 * inf), so with the bits of numpy's
            # 0/0 (and a NaN ``a`` propagates), not the constant math.nan
            return (a * b) * math.inf
        return math.copysign(math.inf, a) * math.copysign(1.0, b)
    return a / b


@compiled
def sign(e):
    """``np.sign`` of a float: 0 at ``+-0``, NaN at NaN."""
    return 1.0 if e > 0.0 else (-1.0 if e < 0.0 else (0.0 if e == 0.0 else e))
