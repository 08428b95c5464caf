"""Intervals of hybrid time during which a follower is in a given mode.

A bound of the paper applies only while the controller it is proven for is
active (eq. 11 while U1 runs, eq. 15 and 17 while U2 runs, eq. 20 while U3
runs), counted from the instant the controller was switched on.  This module
turns the per-sample mode array of a trace into those intervals.

Conventions of the hybrid time axis (docs/interfaces.md, ``Trace``): a jump
is stored as two samples with the same ``t``, the first in the old mode and
the second in the new one.  An interval therefore starts at the time of the
first sample in the mode and ends at the time of the last sample in the
mode, which is the time of the jump that leaves it; an interval still open
at the end of the trace ends at ``t[-1]`` and is flagged ``closed=False``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ModeInterval", "mode_intervals", "activation_times"]


@dataclass(frozen=True)
class ModeInterval:
    """One visit of a follower to a mode.

    Attributes
    ----------
    start, end : float
        Activation time and deactivation time [s]; ``start == end`` for a mode
        passed through at a jump instant only.
    first, last : int
        Indices of the first and last samples of the trace in the mode.
    closed : bool
        ``True`` when the mode was left before the end of the trace.
    """

    start: float
    end: float
    first: int
    last: int
    closed: bool

    def as_tuple(self) -> tuple[float, float]:
        """Return ``(start, end)`` in seconds."""
        return (self.start, self.end)


def mode_intervals(t, modes, mode) -> list[ModeInterval]:
    """Maximal runs of consecutive samples in ``mode``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Non-decreasing time axis [s]; a value repeats at jump instants.
    modes : array_like, shape (n,)
        Mode of one follower at every sample (location names or indices).
    mode : str or int
        The mode whose visits are wanted.

    Returns
    -------
    list of ModeInterval
        In chronological order.

    Raises
    ------
    ValueError
        If ``t`` and ``modes`` differ in length or ``t`` decreases.
    """
    t = np.asarray(t, dtype=float)
    modes = np.asarray(modes)
    if t.shape != modes.shape or t.ndim != 1:
        raise ValueError(f"t and modes must be 1-D of equal length, got {t.shape} and {modes.shape}")
    if t.size and np.any(np.diff(t) < 0):
        raise ValueError("t must be non-decreasing (hybrid time axis)")
    inside = modes == mode
    if not inside.any():
        return []
    # Edges of the boolean mask: +1 where a run starts, -1 after it ends.
    edges = np.diff(np.concatenate(([0], inside.astype(np.int8), [0])))
    firsts = np.flatnonzero(edges == 1)
    lasts = np.flatnonzero(edges == -1) - 1
    n = t.size
    return [
        ModeInterval(float(t[a]), float(t[b]), int(a), int(b), bool(b < n - 1))
        for a, b in zip(firsts, lasts)
    ]


def activation_times(t, modes, mode) -> np.ndarray:
    """Instants at which ``mode`` becomes active, including ``t[0]`` if it is the initial mode.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time axis [s].
    modes : array_like, shape (n,)
        Mode of one follower at every sample.
    mode : str or int
        The mode of interest.

    Returns
    -------
    numpy.ndarray, shape (m,)
        Activation times [s], chronological.
    """
    return np.array([iv.start for iv in mode_intervals(t, modes, mode)], dtype=float)
