"""Bound-versus-trace reports for the supervisory leader-follower controller.

``build_report(scenario, trace, out_dir)`` checks a simulated trace against
every analytical bound of the paper, each only where it applies, judges the
switching, and writes ``report.html`` (self-contained), ``report.md`` with
``figures/*.png`` and ``verdicts.json``.  The bounds are declared once in
:mod:`reports.registry` (``BOUNDS``, ``get``, ``evaluate_trace``: the
per-run call of campaigns, with each bound's robustness).  The pieces are
usable on their own: the bound checker (:func:`check_upper_bound`,
:func:`check_deadline`) and the mode intervals work on plain numpy arrays;
every figure has a ``*_data`` function (:mod:`reports.figdata`,
:mod:`reports.matrix`) that returns the numbers without drawing.  Importing
``reports`` does not import matplotlib; drawing uses
``matplotlib.figure.Figure`` without pyplot and never changes the backend.

References
----------
M. Guerra, D. Efimov, G. Zheng, W. Perruquetti, "Robust Decentralized
Supervisory Control in a Leader-Follower Configuration with Obstacle
Avoidance", IFAC MICNON 2015: eq. 11, 15, 17, 20, Lemma 2, section 3.4,
Conjecture 5.
"""

from hybrid.atomic import atomic_write_bytes, atomic_write_json, atomic_write_text
from .bounds import BoundResult, check_deadline, check_parameter, check_upper_bound, interval_mask
from .build import build_report
from .checks import Check, Tolerances, tolerances_for
from .registry import BOUNDS, Bound, evaluate_trace
from .intervals import ModeInterval, activation_times, mode_intervals
from .verdicts import SCHEMA_VERSION, VerdictsSchemaError, validate_verdicts, write_verdicts

__all__ = [
    "build_report",
    "BoundResult", "check_upper_bound", "check_deadline", "check_parameter", "interval_mask",
    "ModeInterval", "mode_intervals", "activation_times",
    "Check", "Tolerances", "tolerances_for",
    "BOUNDS", "Bound", "evaluate_trace",
    "SCHEMA_VERSION", "VerdictsSchemaError", "validate_verdicts", "write_verdicts",
    "atomic_write_bytes", "atomic_write_text", "atomic_write_json",
]
