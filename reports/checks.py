"""The records a bound check produces, its tolerances, and the run's closest approaches.

The bounds themselves (what is checked where) are declared in
:mod:`reports.registry`; this module holds :class:`Check`, the result of
one bound for one follower together with what it was computed from (the
figures draw exactly that), the tolerances of the comparisons per semantics
(:func:`tolerances_for`), and :func:`summary_numbers`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from formation_model.simulation import min_pair_distances

from .bounds import BoundResult

__all__ = ["Check", "Tolerances", "tolerances_for", "summary_numbers"]


@dataclass(frozen=True)
class Check:
    """A bound verdict together with what it was computed from (for the figures).

    Attributes
    ----------
    result : BoundResult
        The verdict, with ``id``, ``equation``, ``robot`` set.
    value : numpy.ndarray or None, shape (n,)
        The checked signal over the whole trace (``None`` for parameter checks).
    bound : callable, float or None
        What the signal was compared with (``bound(ts, interval)`` for envelopes).
    intervals : list
        Where the bound applied.
    """

    result: BoundResult
    value: np.ndarray | None
    bound: Callable | float | None
    intervals: list

    @property
    def id(self) -> str:
        """Bound id (:mod:`reports.registry`)."""
        return self.result.id

    @property
    def robot(self) -> str | None:
        """Follower label."""
        return self.result.robot

    @property
    def holds(self) -> bool | None:
        """``True``/``False``; ``None`` when the bound never applied."""
        return self.result.holds

    @property
    def margin(self) -> float | None:
        """Worst signed margin (unit of the signal); ``None`` when the bound never applied."""
        return self.result.margin

    @property
    def robustness(self) -> float:
        """Signed margin, ``+inf`` when the bound never applied (it cannot be violated then)."""
        return math.inf if self.result.margin is None else float(self.result.margin)


@dataclass(frozen=True)
class Tolerances:
    """Absolute tolerances of the comparisons.

    Attributes
    ----------
    angle : float
        On angle envelopes [rad].  In sampled semantics this is the
        semantics' ``surface_tol``, the tolerance that stands for
        ``eps_f = 0`` there (docs/design.md §3, sampled-data time).
    distance : float
        On distances and on ``z_2i`` [m or -].
    """

    angle: float
    distance: float


def tolerances_for(semantics: dict | None) -> Tolerances:
    """Tolerances suited to the semantics a trace was produced with.

    Parameters
    ----------
    semantics : dict or None
        ``trace.semantics`` (``Continuous.to_dict()`` or ``Sampled.to_dict()``).

    Returns
    -------
    Tolerances
        Sampled: ``angle = surface_tol``; continuous: ``1e-6`` rad, far above
        the solver and event-location tolerances (1e-8 .. 1e-10) and far
        below any violation worth reporting.  ``distance = 1e-6`` in both.
    """
    sem = semantics or {}
    if sem.get("name") == "sampled":
        return Tolerances(angle=float(sem.get("surface_tol", 1e-3)), distance=1e-6)
    return Tolerances(angle=1e-6, distance=1e-6)


def summary_numbers(t, sig: dict, obstacles) -> dict[str, Any]:
    """Closest approaches over the run, for the report's summary.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time axis [s].
    sig : dict
        Signals with ``x``, ``y`` (n, N).
    obstacles : array_like, shape (N_o, 2)
        Obstacle positions [m].

    Returns
    -------
    dict
        ``min_separation`` [m] between any two robots (leader included) and
        its time ``min_separation_t`` [s]; ``min_obstacle_distance`` [m]
        (``None`` without obstacles).
    """
    t = np.asarray(t, float)
    x = np.asarray(sig["x"], float)
    y = np.asarray(sig["y"], float)
    # The simulator's own pairwise closest distance (one copy of that computation).
    per_t = min_pair_distances(np.stack([x, y], axis=-1))
    k = int(np.argmin(per_t))
    obstacles = np.asarray(obstacles, float).reshape(-1, 2)
    if len(obstacles):
        do = np.hypot(x[:, :, None] - obstacles[None, None, :, 0], y[:, :, None] - obstacles[None, None, :, 1])
        mo = float(do.min())
    else:
        mo = None
    return {"min_separation": float(per_t[k]), "min_separation_t": float(t[k]), "min_obstacle_distance": mo}

