"""Checking a sampled signal against an upper bound on intervals of hybrid time.

This is the numerical core of the report: it knows nothing about robots.
Given the time axis of a trace (with the repeated instants of its jumps), a
signal, an upper bound (a constant, an array over the samples, or an
envelope computed per interval from that interval's activation instant) and
the intervals where the bound applies, it answers whether the bound holds,
by how much (a signed margin ``bound - value``, positive when it holds), and
when it was first violated.

Samples are selected per interval by time, both ends included, so that at a
jump instant both stored samples (before and after the jump, same continuous
state) are checked: the bound is then also tested at the exact switching
instants and not only between them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence

import numpy as np

from hybrid.jsonio import to_jsonable

__all__ = [
    "BoundResult",
    "DEFAULT_ATOL",
    "check_upper_bound",
    "upper_margin",
    "check_deadline",
    "check_parameter",
    "interval_mask",
    "interval_bounds",
]

#: Default absolute tolerance on margins.  Continuous-time event location
#: leaves a crossing within about ``1e-9`` of the guard level, so a bound
#: met with equality at a switching instant (``z_1i = Delta_i`` when leaving
#: ``following``) must not be reported as violated.
DEFAULT_ATOL = 1e-8


@dataclass(frozen=True)
class BoundResult:
    """Verdict of one bound for one robot.

    Attributes
    ----------
    id : str
        Stable identifier of the bound, e.g. ``"eq11_eps_f_envelope"``.
    equation : str
        Where the bound comes from in the paper, e.g. ``"eq. 11"``.
    robot : str or None
        Follower label the bound is about, ``None`` for a bound on the group.
    holds : bool or None
        ``True`` if ``bound - value >= -atol`` at every checked sample,
        ``False`` otherwise; ``None`` when the bound never applied (no
        interval, or no sample inside the intervals).
    margin : float or None
        Worst signed margin ``min(bound - value)`` over the checked samples,
        in the unit of the signal; ``None`` when it never applied.
    worst_t : float or None
        Time [s] of the worst margin.
    first_violation_t : float or None
        Time [s] of the first checked sample whose margin is below ``-atol``;
        ``None`` when the bound holds.  Its resolution is the sampling of
        the trace.
    applies_from, applies_to : float or None
        Start of the first and end of the last interval where the bound was
        checked [s].
    n_checked : int
        Number of samples (or, for deadlines, intervals) that were checked.
    kind : str
        ``"trace"`` (signal against a bound at samples), ``"deadline"``
        (time to reach a condition) or ``"parameter"`` (an inequality
        between parameters, no sample involved).
    atol : float
        Tolerance used for ``holds``.
    meaning : str
        One line for a reader.
    detail : str
        How the bound was evaluated (intervals skipped, vacuous cases...).
    """

    holds: bool | None
    margin: float | None
    worst_t: float | None
    first_violation_t: float | None
    applies_from: float | None
    applies_to: float | None
    n_checked: int
    atol: float
    kind: str = "trace"
    id: str = ""
    equation: str = ""
    robot: str | None = None
    meaning: str = ""
    detail: str = ""

    def labelled(self, **kw) -> "BoundResult":
        """Return a copy with metadata fields (``id``, ``equation``, ``robot``, ...) set."""
        return replace(self, **kw)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict in the key order of ``verdicts.json`` (see :mod:`reports.verdicts`)."""
        return {
            "id": self.id,
            "equation": self.equation,
            "robot": self.robot,
            "holds": self.holds,
            "margin": to_jsonable(self.margin),
            "first_violation_t": to_jsonable(self.first_violation_t),
            "applies_from": to_jsonable(self.applies_from),
            "applies_to": to_jsonable(self.applies_to),
            "worst_t": to_jsonable(self.worst_t),
            "n_checked": int(self.n_checked),
            "kind": self.kind,
            "atol": float(self.atol),
            "meaning": self.meaning,
            "detail": self.detail,
        }


def interval_bounds(iv) -> tuple[float, float]:
    """``(start, end)`` [s] of an interval given as a pair or an object with ``start``/``end``."""
    if hasattr(iv, "start") and hasattr(iv, "end"):
        return float(iv.start), float(iv.end)
    start, end = iv
    return float(start), float(end)


def _windows(t):
    """``window(a, b)``: the indices of the samples of ``t`` in ``[a, b]``, in order.

    On a hybrid time axis the samples of a closed interval are one
    contiguous run, found by bisection (``searchsorted``) instead of a mask
    over the whole trace per interval: the same samples in the same order,
    in ``O(log n)`` (a run reduces 30-odd bounds x visits, issue 19). An
    unordered axis gets the mask.
    """
    if t.size < 2 or not np.any(t[1:] < t[:-1]):
        def window(a, b):
            lo = int(np.searchsorted(t, a, side="left"))
            return np.arange(lo, max(lo, int(np.searchsorted(t, b, side="right"))))
    else:
        def window(a, b):
            return np.flatnonzero((t >= a) & (t <= b))
    return window


def interval_mask(t, intervals) -> np.ndarray:
    """Boolean mask of the samples lying in any of the closed intervals.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time axis [s].
    intervals : sequence of (start, end) or objects with ``start``/``end``
        Closed time intervals [s].

    Returns
    -------
    numpy.ndarray of bool, shape (n,)
    """
    t = np.asarray(t, dtype=float)
    mask = np.zeros(t.shape, dtype=bool)
    for iv in intervals:
        a, b = interval_bounds(iv)
        mask |= (t >= a) & (t <= b)
    return mask


def upper_margin(bound, value):
    """Margin ``bound - value`` of an upper bound, sample by sample.

    A non-finite value of the signal gives ``-inf`` (a bound cannot be
    claimed on a signal that is not a number), as does a NaN bound; an
    infinite bound (``+inf``) gives ``+inf`` (``inf - inf`` cannot happen:
    the value is finite there).
    """
    with np.errstate(invalid="ignore"):
        m = bound - value
    m = np.where(np.isfinite(value), m, -np.inf)
    return np.where(np.isnan(m), -np.inf, m)


def check_upper_bound(
    t,
    value,
    bound: float | np.ndarray | Callable[[np.ndarray, Any], np.ndarray],
    intervals: Sequence,
    *,
    atol: float = DEFAULT_ATOL,
    valid=None,
) -> BoundResult:
    """Check ``value(t) <= bound(t)`` on every sample inside ``intervals``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Non-decreasing time axis [s]; jump instants appear twice.
    value : array_like, shape (n,)
        The signal (e.g. ``|eps_f|`` [rad] or ``z_1i`` [m]).
    bound : float, array_like of shape (n,), or callable
        The upper bound.  A callable is called once per interval as
        ``bound(ts, interval)`` with the times ``ts`` of the samples in that
        interval and the interval object as given, and returns the bound at
        those times.  This is how an envelope that starts at each activation
        (eq. 11, 15, 17, 20) is supplied.
    intervals : sequence of (start, end) or objects with ``start``/``end``
        Closed time intervals [s] where the bound applies.
    atol : float, optional
        Absolute tolerance: a sample violates the bound when
        ``bound - value < -atol``.
    valid : array_like of bool, shape (n,), optional
        Samples where the signal is defined; the others are not checked
        (e.g. the avoidance angle ``gamma_i`` while no robot takes part in
        the manoeuvre).  Default: all samples.

    Returns
    -------
    BoundResult
        Without metadata; attach it with :meth:`BoundResult.labelled`.

    Notes
    -----
    A non-finite value of the signal counts as a violation (margin
    ``-inf``): a bound cannot be claimed on a signal that is not a number.
    An infinite bound (``+inf``) counts as satisfied.
    """
    t = np.asarray(t, dtype=float)
    value = np.asarray(value, dtype=float)
    if value.shape != t.shape:
        raise ValueError(f"value has shape {value.shape}, t has {t.shape}")
    if not callable(bound):
        bound_arr = np.broadcast_to(np.asarray(bound, dtype=float), t.shape)
    keep = None if valid is None else np.asarray(valid, dtype=bool)
    window = _windows(t)
    ts_all, m_all = [], []
    starts, ends = [], []
    for iv in intervals:
        a, b = interval_bounds(iv)
        sel = window(a, b)
        if keep is not None:
            sel = sel[keep[sel]]
        if not sel.size:
            continue
        ts = t[sel]
        if callable(bound):
            bv = np.asarray(bound(ts, iv), dtype=float)
            bv = np.broadcast_to(bv, ts.shape)
        else:
            bv = bound_arr[sel]
        m = upper_margin(bv, value[sel])
        ts_all.append(ts)
        m_all.append(m)
        starts.append(a)
        ends.append(b)
    if not ts_all:
        return BoundResult(None, None, None, None, None, None, 0, atol)
    ts = np.concatenate(ts_all)
    m = np.concatenate(m_all)
    # Intervals may be given in any order; report times chronologically.
    order = np.argsort(ts, kind="stable")
    ts, m = ts[order], m[order]
    k = int(np.argmin(m))
    bad = np.flatnonzero(m < -atol)
    first = float(ts[bad[0]]) if bad.size else None
    return BoundResult(
        holds=not bad.size,
        margin=float(m[k]),
        worst_t=float(ts[k]),
        first_violation_t=first,
        applies_from=float(min(starts)),
        applies_to=float(max(ends)),
        n_checked=int(ts.size),
        atol=atol,
    )


def check_deadline(
    t,
    reached,
    intervals: Sequence,
    durations,
) -> BoundResult:
    """Check that a condition is reached within a given time after each interval starts.

    Used for Lemma 2, item 3: after each activation of the rendezvous
    control, ``z_1i <= delta_i`` within ``T_rdv``.

    Parameters
    ----------
    t : array_like, shape (n,)
        Time axis [s].
    reached : array_like of bool, shape (n,)
        Whether the condition holds at each sample.
    intervals : sequence of (start, end) or objects with ``start``/``end``
        The intervals of activity of the controller [s].
    durations : float or sequence of float
        Allowed time [s] from each interval's start, one per interval or one
        for all.

    Returns
    -------
    BoundResult
        ``margin`` is in seconds: ``deadline - t_reach`` for the worst
        interval, where ``t_reach`` is the first sample in the interval at
        which the condition holds.  An interval that passes its deadline
        without reaching the condition has ``t_reach`` replaced by its end
        (the lateness is then at least ``-margin``) and
        ``first_violation_t`` is the first sample after the deadline.  An
        interval that ends before its deadline without reaching the
        condition (the controller was switched off, or the trace ended)
        cannot decide the bound and is skipped; ``detail`` counts them.
        ``n_checked`` counts the decided intervals.
    """
    t = np.asarray(t, dtype=float)
    reached = np.asarray(reached, dtype=bool)
    ivs = list(intervals)
    durations = np.broadcast_to(np.asarray(durations, dtype=float), (len(ivs),))
    margins, worst_ts, viol_ts, starts, ends = [], [], [], [], []
    skipped = 0
    window = _windows(t)
    for iv, dur in zip(ivs, durations):
        a, b = interval_bounds(iv)
        deadline = a + float(dur)
        sel = window(a, b)
        hit = sel[reached[sel]] if sel.size else sel
        if hit.size:
            tr = float(t[hit[0]])
        elif b > deadline:
            tr = b
        else:
            skipped += 1
            continue
        margins.append(deadline - tr)
        worst_ts.append(tr)
        if tr > deadline:
            after = sel[t[sel] > deadline]
            viol_ts.append(float(t[after[0]]))
        starts.append(a)
        ends.append(b)
    detail = (f"{skipped} interval(s) ended before their deadline without reaching the condition (undecided)"
              if skipped else "")
    if not margins:
        return BoundResult(None, None, None, None, None, None, 0, 0.0, kind="deadline", detail=detail)
    k = int(np.argmin(margins))
    return BoundResult(
        holds=not viol_ts,
        margin=float(margins[k]),
        worst_t=float(worst_ts[k]),
        first_violation_t=min(viol_ts) if viol_ts else None,
        applies_from=float(min(starts)),
        applies_to=float(max(ends)),
        n_checked=len(margins),
        atol=0.0,
        kind="deadline",
        detail=detail,
    )


def check_parameter(lhs: float, rhs: float, applies_from: float | None, applies_to: float | None) -> BoundResult:
    """Verdict of a strict inequality ``lhs > rhs`` between parameters.

    Used for the section 3.4 condition ``lambda_i > t_ca v_max``, which the
    paper states as what rules out collisions during the orientation phase
    of the avoidance control; it is a property of the parameters, valid over
    the whole run.

    Parameters
    ----------
    lhs, rhs : float
        The two sides, in the same unit.
    applies_from, applies_to : float or None
        The span of the run [s] the guarantee covers.

    Returns
    -------
    BoundResult
        ``margin = lhs - rhs``; ``holds`` when it is strictly positive.
    """
    margin = float(lhs) - float(rhs)
    return BoundResult(
        holds=bool(margin > 0),
        margin=margin,
        worst_t=None,
        first_violation_t=None if margin > 0 else applies_from,
        applies_from=applies_from,
        applies_to=applies_to,
        n_checked=1,
        atol=0.0,
        kind="parameter",
    )
