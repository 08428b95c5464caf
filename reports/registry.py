"""The registry of the paper's bounds: one declared entry per bound, evaluated per follower.

Every bound the report checks is a :class:`Bound`: its id, the equation it
comes from, where it applies (a supervisor mode, the whole ``run``, or the
``parameters``), the signal, the bound as text, the units, one line of
meaning, and an ``evaluate`` function that checks it for one follower.
Reports, figures, ensembles and falsification read this one table
(docs/design.md §10); adding a bound means adding one small function and
one entry of :data:`BOUNDS`. A bound on a signal (``value <= bound`` on
the intervals where it applies) is declared by that comparison, an
:class:`Upper`: its check and the margins of a campaign's rows
(:func:`margins`, many followers at once) are both derived from it.

The one function campaigns call per run is :func:`evaluate_trace`::

    from formation_model import scenario, simulate_scenario
    from reports import registry
    trace = simulate_scenario(scenario.load("paper"))
    for c in registry.evaluate_trace(trace):
        c.id, c.robot, c.holds, c.margin, c.robustness

**Robustness.**  Each result carries the signed margin of its bound, the
worst value of ``bound - signal`` over the samples where the bound applies
(seconds for the deadline of Lemma 2, ``lhs - rhs`` for a parameter
inequality): negative means violated, and it is the quantity falsification
minimises.  A bound that never applied on the trace (the follower never
entered the mode, ``Upsilon_i`` undefined) has ``holds = None``,
``margin = None`` and ``robustness = +inf``: it cannot be violated by that
trace.  ``holds`` compares the margin with the tolerance of the semantics
(``margin >= -atol``, :class:`reports.checks.Tolerances`), so a margin in
``[-atol, 0)`` still holds; the robustness is the raw margin.

This module does not import matplotlib.

References
----------
Guerra et al., IFAC MICNON 2015: eq. 11, 15, 17, 20, Lemma 2, after eq. 12,
section 3.4, Conjecture 5.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from proofs import bounds as pbounds
from proofs import envelopes as penv

from .bounds import DEFAULT_ATOL, check_deadline, check_parameter, check_upper_bound, interval_bounds, upper_margin
from .checks import Check, Tolerances, tolerances_for
from .intervals import ModeInterval, mode_intervals

__all__ = [
    "Bound", "FollowerSignals", "Upper", "BOUNDS", "get", "followers_of", "evaluate", "margins", "evaluate_trace",
    "robustness",
    "EQ11", "EQ15", "EQ17", "LEMMA2", "FOLLOWING_ZONE", "EQ20", "Z2_UPSILON", "CONJ5_Z1", "CONJ5_Z2",
    "LAMBDA_CLEARANCE", "MIN_SEPARATION", "markdown_table",
]

#: Text of the ``detail`` of a bound on ``Upsilon_i`` when Conjecture 5's
#: denominator is not positive (``proofs.check`` then gives ``None``).
_UPSILON_UNDEFINED = "Upsilon_i undefined: 1 + lambda_i - t_ca v_max <= 0 (section 3.4 condition fails)"


@dataclass(frozen=True)
class FollowerSignals:
    """What the bounds of one follower are evaluated on.

    Attributes
    ----------
    t : numpy.ndarray, shape (n,)
        Hybrid time axis [s] (jump instants repeated).
    robot : str
        Follower label.
    following, rendezvous, avoidance : list of ModeInterval
        The visits of the follower to each supervisor mode (eq. 7-8).
    z1, z2 : numpy.ndarray, shape (n,)
        ``z_1i`` [m] (eq. 2) and ``z_2i`` [-] (eq. 3).
    eps_f, eps_rdv, gamma : numpy.ndarray, shape (n,)
        ``|eps_f|`` (eq. 9), ``|eps_rdv|`` (section 3.3), ``|gamma_i|``
        (section 3.4, ``nan`` while nobody takes part) [rad].
    clearance : numpy.ndarray, shape (n,)
        Distance to the nearest other robot (leader included) or obstacle [m].
    rdv_t1 : dict
        Per rendezvous visit (keyed by its first sample index), ``(t1,
        z1(t1))``: the end of the orientation phase, the first sample of the
        visit with ``|eps_rdv| <= kappa pi/2`` (eq. 17); ``(inf, z1(t0))``
        when the visit never ends it.
    params : dict
        Run parameters (``trace.params``).
    delta, Delta, lam, Upsilon : float
        ``delta_i``, ``Delta_i`` [m], ``lambda_i`` [m] and ``Upsilon_i``
        [-] (``nan`` where undefined) of this follower.
    t_ca_v_max : float
        ``t_ca v_max`` [m] (section 3.4).
    tol : Tolerances
        Comparison tolerances of the semantics.
    """

    t: np.ndarray
    robot: str
    following: list
    rendezvous: list
    avoidance: list
    z1: np.ndarray
    z2: np.ndarray
    eps_f: np.ndarray
    eps_rdv: np.ndarray
    gamma: np.ndarray
    clearance: np.ndarray
    rdv_t1: dict
    params: dict
    delta: float
    Delta: float
    lam: float
    Upsilon: float
    t_ca_v_max: float
    tol: Tolerances

    @property
    def whole(self) -> list[tuple[float, float]]:
        """The whole run as one interval [s]."""
        return [(float(self.t[0]), float(self.t[-1]))]


@dataclass(frozen=True)
class Bound:
    """One bound of the paper, declared.

    Attributes
    ----------
    id : str
        Stable identifier (``verdicts.json``, ``runs.csv`` columns).
    equation : str
        Where the paper states it.
    applies : str
        ``"following"``, ``"rendezvous"``, ``"avoidance"`` (each visit to
        that mode, from its activation), ``"run"`` (the whole run) or
        ``"parameters"`` (an inequality between parameters).
    signal : str
        The checked signal (name in ``formation_model.signals``).
    bound : str
        The bound, as text.
    units : str
        Unit of the signal and of the margin.
    meaning : str
        One line for a reader.
    evaluate : callable
        ``evaluate(bound, follower: FollowerSignals) -> Check``.
    upper : callable, optional
        ``upper(follower) -> Upper`` of a bound checked as an upper bound on
        a signal (its ``evaluate`` is then the check derived from it, and
        :func:`margins` reduces it with the others); ``None`` for the
        others (a deadline, a parameter inequality).
    """

    id: str
    equation: str
    applies: str
    signal: str
    bound: str
    units: str
    meaning: str
    evaluate: Callable[["Bound", FollowerSignals], Check]
    upper: Callable[[FollowerSignals], "Upper"] | None = None

    def check(self, f: FollowerSignals) -> Check:
        """Evaluate this bound for one follower."""
        return self.evaluate(self, f)

    def _labelled(self, result, f: FollowerSignals, value, bound, intervals, detail: str = "") -> Check:
        res = result.labelled(id=self.id, equation=self.equation, robot=f.robot, meaning=self.meaning,
                              **({"detail": detail} if detail else {}))
        return Check(res, value, bound, list(intervals))


def _p(f: FollowerSignals, key: str) -> float:
    return float(f.params[key])


@dataclass(frozen=True)
class Upper:
    """A bound checked as ``value <= bound`` on intervals: the comparison ``check_upper_bound`` makes.

    The bounds on a signal declare this (their ``upper``) rather than their
    check: :meth:`Bound.check` derives the check from it, and
    :func:`margins` the margins of many followers at once.

    Attributes
    ----------
    value : numpy.ndarray, shape (n,)
        The checked signal.
    bound : float or callable
        A constant, or an envelope ``bound(ts, iv)`` of the samples ``ts``
        of a visit ``iv`` (:class:`reports.intervals.ModeInterval`),
        elementwise in ``ts`` and in the visit's attributes (it is also
        evaluated with a :class:`_StackedVisits`, see :func:`_bound_values`).
    intervals : list
        Where the bound applies (visits, or :attr:`FollowerSignals.whole`).
    atol : float
        Tolerance of ``holds``.
    valid : numpy.ndarray of bool, shape (n,), optional
        The samples where the signal is defined (the others are not checked).
    detail : str
        The check's ``detail``.
    shown : tuple or None
        ``(value, bound)`` the :class:`Check` keeps for the figures when they
        are not the checked ones (a lower bound checked on the negated signal).
    """

    value: np.ndarray
    bound: float | Callable
    intervals: list
    atol: float = DEFAULT_ATOL
    valid: np.ndarray | None = None
    detail: str = ""
    shown: tuple | None = None


@dataclass(frozen=True)
class _StackedVisits:
    """The visits of one mode as one interval-like object: each attribute of
    :class:`reports.intervals.ModeInterval` as an array with one entry per
    sample of the visits' windows (the visit's value repeated over its window)."""

    start: np.ndarray
    end: np.ndarray
    first: np.ndarray
    last: np.ndarray


_STACKED_FIELDS = tuple(f.name for f in dataclasses.fields(_StackedVisits))


def _windows(t, intervals):
    """The samples ``check_upper_bound`` checks on each interval, all intervals at once.

    Its window of an interval: the samples of ``[start, end]`` by time, a
    contiguous run of a non-decreasing axis found by bisection
    (``mode_intervals`` refused any other axis).

    Returns
    -------
    idx : numpy.ndarray of int
        The windows' samples, interval after interval (a sample in two
        windows is in both, as it is checked in both).
    visit : numpy.ndarray of int
        The interval of each entry of ``idx``.
    offsets : numpy.ndarray of int
        Interval ``k``'s entries are ``offsets[k]:offsets[k + 1]``.
    """
    ends = np.array([interval_bounds(iv) for iv in intervals], dtype=float).reshape(-1, 2)
    lo = np.searchsorted(t, ends[:, 0], side="left")
    hi = np.maximum(lo, np.searchsorted(t, ends[:, 1], side="right"))
    offsets = np.concatenate(([0], np.cumsum(hi - lo)))
    visit = np.repeat(np.arange(len(intervals)), hi - lo)
    return np.arange(offsets[-1]) - offsets[visit] + lo[visit], visit, offsets


def _bound_values(bound, t, intervals, idx, visit):
    """The bound at the windows' samples: a constant broadcast, an envelope in one call.

    An envelope of this module is a :class:`proofs.formula.Formula` of the
    visit's attributes, elementwise in them: evaluated once with a
    :class:`_StackedVisits` in place of the visit, it gives at each sample
    the number its visit's own call gives, bit for bit, where
    ``check_upper_bound`` would call it once per visit (3 to 6 visits of a
    mode a follower on average in a 60 s ``paper`` run, up to 14; issue 19).
    """
    if not callable(bound):
        return np.broadcast_to(np.asarray(bound, dtype=float), idx.shape)
    stacked = _StackedVisits(*(np.array([getattr(iv, name) for iv in intervals])[visit]
                               for name in _STACKED_FIELDS))
    return np.broadcast_to(np.asarray(bound(t[idx], stacked), dtype=float), idx.shape)


def _per_visit(u: Upper, t):
    """``u.bound`` for ``check_upper_bound``: evaluated once over all visits, served visit by visit.

    ``check_upper_bound`` calls its bound per visit with the samples of the
    visit's window less those not ``valid``; each call gets its visit's
    share of :func:`_bound_values`.
    """
    if not callable(u.bound) or not u.intervals:
        return u.bound
    idx, visit, offsets = _windows(t, u.intervals)
    values = _bound_values(u.bound, t, u.intervals, idx, visit)
    position = {iv.first: k for k, iv in enumerate(u.intervals)}

    def bound(ts, iv):
        k = position[iv.first]
        window = slice(offsets[k], offsets[k + 1])
        return values[window] if u.valid is None else values[window][u.valid[idx[window]]]
    return bound


def _upper(b: Bound, f: FollowerSignals) -> Check:
    """The check of a bound declared by its :class:`Upper`."""
    u = b.upper(f)
    r = check_upper_bound(f.t, u.value, _per_visit(u, f.t), u.intervals, atol=u.atol, valid=u.valid)
    value, bound = (u.value, u.bound) if u.shown is None else u.shown
    return b._labelled(r, f, value, bound, u.intervals, u.detail)


# --- one function per bound -------------------------------------------------

def _eq11(f: FollowerSignals) -> Upper:
    # eq. 11, restarted at each activation of U1 with eps0 = |eps_f(t0)|.
    def env(ts, iv: ModeInterval, e=f.eps_f):
        return penv.eps_f_envelope(ts, iv.start, e[iv.first], f.params["K_f"], f.params["rho_f"])

    return Upper(f.eps_f, env, f.following, f.tol.angle)


def _eq15(f: FollowerSignals) -> Upper:
    def env(ts, iv: ModeInterval, e=f.eps_rdv):
        return penv.eps_rdv_envelope(ts, iv.start, e[iv.first], f.params["K_rdv"], f.params["rho_rdv"])

    return Upper(f.eps_rdv, env, f.rendezvous, f.tol.angle)


def _eq17(f: FollowerSignals) -> Upper:
    p = f.params
    # f.rdv_t1 by a visit's first sample, as arrays: an index array of visits reads them too
    t1_at, z1_t1_at = np.full(f.t.shape, np.nan), np.full(f.t.shape, np.nan)
    for first, (t1, z1_t1) in f.rdv_t1.items():
        t1_at[first], z1_t1_at[first] = t1, z1_t1

    def env(ts, iv: ModeInterval, z=f.z1):
        return penv.z1_rdv_envelope(ts, iv.start, t1_at[iv.first], z[iv.first], z1_t1_at[iv.first],
                                    p["v_L_max"], p["K_rdv"], p["rho_rdv"], p["rho_1"])

    return Upper(f.z1, env, f.rendezvous, f.tol.distance)


def _lemma2(b: Bound, f: FollowerSignals) -> Check:
    # Lemma 2, item 3: T_rdv = (z1(t1) - delta_i)/rho_1 + T_rdv_bar; a visit
    # that never ends its orientation phase uses the worst case
    # z1(t1) <= z1(t0) + v_L_max T_rdv_bar of eq. 17.
    # Both formulas once over the visits (elementwise), each visit taking its case.
    p = f.params
    t1, z1_t1 = (np.array([f.rdv_t1[iv.first][k] for iv in f.rendezvous], dtype=float) for k in (0, 1))
    z1_t0 = f.z1[[iv.first for iv in f.rendezvous]]
    durations = np.where(np.isfinite(t1), pbounds.T_rdv(z1_t1, f.delta, p["rho_1"], p["K_rdv"], p["rho_rdv"]),
                         pbounds.T_rdv_worst(z1_t0, f.delta, p["rho_1"], p["K_rdv"], p["rho_rdv"], p["v_L_max"]))
    r = check_deadline(f.t, f.z1 <= f.delta + f.tol.distance, f.rendezvous, durations)
    return b._labelled(r, f, f.z1, None, f.rendezvous)


def _following_zone(f: FollowerSignals) -> Upper:
    return Upper(f.z1, f.Delta, f.following, f.tol.distance)


def _eq20(f: FollowerSignals) -> Upper:
    # eq. 20 from gamma0 = gamma(t0); gamma is undefined (nan) while no robot
    # takes part, and such samples are not checked.  Should it be undefined
    # at the activation itself, the envelope starts at the first sample of
    # the visit where it is defined.
    defined = np.isfinite(f.gamma)
    n = f.t.size
    # the first sample at or after each sample where gamma is defined (n where none is)
    next_defined = np.minimum.accumulate(np.where(defined, np.arange(n), n)[::-1])[::-1]

    def env(ts, iv: ModeInterval, g=f.gamma):
        k = next_defined[iv.first]
        start = np.minimum(k, n - 1)
        return np.where(k <= iv.last, penv.gamma_envelope(ts, f.t[start], g[start], f.params["rho_2"]), np.inf)

    n_undef = int(sum((~defined[iv.first:iv.last + 1]).sum() for iv in f.avoidance))
    detail = (f"{n_undef} sample(s) in avoidance without participants (gamma undefined) not checked"
              if n_undef else "")
    return Upper(f.gamma, env, f.avoidance, f.tol.angle, valid=defined, detail=detail)


def _z2_upsilon(f: FollowerSignals) -> Upper:
    if not math.isfinite(f.Upsilon):
        return Upper(f.z2, f.Upsilon, [], detail=_UPSILON_UNDEFINED, shown=(f.z2, None))
    return Upper(f.z2, f.Upsilon, f.avoidance, f.tol.distance)


def _conj5_z1(f: FollowerSignals) -> Upper:
    return Upper(f.z1, float(penv.z1_bound(f.z1[0], f.Delta)), f.whole, f.tol.distance)


def _conj5_z2(f: FollowerSignals) -> Upper:
    if not math.isfinite(f.Upsilon):
        return Upper(f.z2, np.nan, [], detail=_UPSILON_UNDEFINED, shown=(f.z2, None))
    return Upper(f.z2, float(penv.z2_bound(f.z2[0], f.Upsilon)), f.whole, f.tol.distance)


def _lambda_clearance(b: Bound, f: FollowerSignals) -> Check:
    (a, e), = f.whole
    r = check_parameter(f.lam, f.t_ca_v_max, a, e)
    return b._labelled(r, f, None, None, f.whole,
                       f"lambda_i = {f.lam:.6g} m, t_ca v_max = {f.t_ca_v_max:.6g} m")


def _min_separation(f: FollowerSignals) -> Upper:
    guaranteed = f.lam - f.t_ca_v_max
    level = max(guaranteed, 0.0)
    detail = ("guaranteed clearance lambda_i - t_ca v_max "
              + (f"= {guaranteed:.6g} m" if guaranteed > 0 else
                 f"= {guaranteed:.6g} m <= 0: no clearance is guaranteed, checked against 0 (contact)")
              + f"; closest approach {float(f.clearance.min()):.6g} m")
    # A lower bound checked as an upper bound on the negated signal.
    return Upper(-f.clearance, -level, f.whole, f.tol.distance, detail=detail, shown=(f.clearance, level))


# --- the table ----------------------------------------------------------------

EQ11 = Bound("eq11_eps_f_envelope", "eq. 11", "following", "eps_f",
             "(|eps_f(t0)| + rho_f/K_f) exp(-K_f (t - t0)) - rho_f/K_f until t0 + T_eps0_f, then 0", "rad",
             "|eps_f| below the following-orientation envelope from each activation of U1", _upper, _eq11)
EQ15 = Bound("eq15_eps_rdv_envelope", "eq. 15", "rendezvous", "eps_rdv",
             "(|eps_rdv(t0)| + rho_rdv/K_rdv) exp(-K_rdv (t - t0)) - rho_rdv/K_rdv until t0 + T_eps0_rdv, then 0",
             "rad", "|eps_rdv| below the rendezvous-orientation envelope from each activation of U2", _upper, _eq15)
EQ17 = Bound("eq17_z1_envelope", "eq. 17", "rendezvous", "z1",
             "z1(t0) + v_L_max T_rdv_bar until t1, then z1(t1) - rho_1 (t - t1), at least 0", "m",
             "z_1i below the rendezvous distance envelope from each activation of U2", _upper, _eq17)
LEMMA2 = Bound("lemma2_T_rdv", "Lemma 2", "rendezvous", "z1",
               "z1 <= delta_i within T_rdv = (z1(t1) - delta_i)/rho_1 + T_rdv_bar", "s",
               "z_1i reaches delta_i within T_rdv of each activation of U2 (margin in s)", _lemma2)
FOLLOWING_ZONE = Bound("following_z1_le_Delta", "after eq. 12", "following", "z1",
                       "Delta_i = delta_i + v_L_max T_f_bar", "m", "z_1i <= Delta_i while following", _upper,
                       _following_zone)
EQ20 = Bound("eq20_gamma_envelope", "eq. 20", "avoidance", "gamma",
             "max(0, |gamma(t0)| - rho_2 (t - t0))", "rad",
             "|gamma_i| below the avoidance-orientation envelope from each activation of U3", _upper, _eq20)
Z2_UPSILON = Bound("z2_le_Upsilon", "Conjecture 5", "avoidance", "z2",
                   "Upsilon_i = (1 + Lambda_i)/(1 + lambda_i - t_ca v_max) - 1", "-",
                   "z_2i <= Upsilon_i during avoidance", _upper, _z2_upsilon)
CONJ5_Z1 = Bound("conj5_z1", "Conjecture 5", "run", "z1", "max(Delta_i, |z_1i(0)|)", "m",
                 "|z_1i(t)| <= max(Delta_i, |z_1i(0)|) for all t", _upper, _conj5_z1)
CONJ5_Z2 = Bound("conj5_z2", "Conjecture 5", "run", "z2", "max(Upsilon_i, |z_2i(0)|)", "-",
                 "|z_2i(t)| <= max(Upsilon_i, |z_2i(0)|) for all t", _upper, _conj5_z2)
LAMBDA_CLEARANCE = Bound("lambda_gt_tca_vmax", "section 3.4", "parameters", "lambda",
                         "lambda_i > t_ca v_max", "m",
                         "lambda_i > t_ca v_max: no collision during the avoidance orientation phase "
                         "(margin in m)", _lambda_clearance)
MIN_SEPARATION = Bound("min_separation", "section 3.4", "run", "clearance",
                       "clearance >= max(lambda_i - t_ca v_max, 0)", "m",
                       "distance to the nearest robot or obstacle >= lambda_i - t_ca v_max (margin in m)", _upper,
                       _min_separation)

#: Every bound, in report order (the order of ``verdicts.json`` per follower).
BOUNDS: tuple[Bound, ...] = (EQ11, EQ15, EQ17, LEMMA2, FOLLOWING_ZONE, EQ20, Z2_UPSILON, CONJ5_Z1, CONJ5_Z2,
                             LAMBDA_CLEARANCE, MIN_SEPARATION)
_BY_ID = {b.id: b for b in BOUNDS}


def get(bound_id: str) -> Bound:
    """The registered bound ``bound_id``.

    Raises
    ------
    KeyError
        Naming the unknown id and the known ones.
    """
    try:
        return _BY_ID[bound_id]
    except KeyError:
        raise KeyError(f"unknown bound id {bound_id!r}; known: {', '.join(_BY_ID)}") from None


def _follower(t, sig: dict, i: int, robot: str, params: dict, derived: dict, tol: Tolerances) -> FollowerSignals:
    mode = np.asarray(sig["mode"])[:, i]
    rdv = mode_intervals(t, mode, "rendezvous")
    z1 = np.asarray(sig["z1"], float)[:, i]
    eps_rdv = np.abs(np.asarray(sig["eps_rdv"], float)[:, i])
    gate = float(params["kappa"]) * np.pi / 2
    t1s = {}
    for iv in rdv:
        idx = np.arange(iv.first, iv.last + 1)
        ok = idx[eps_rdv[idx] <= gate]
        t1s[iv.first] = (float(t[ok[0]]), float(z1[ok[0]])) if ok.size else (np.inf, float(z1[iv.first]))
    lam = params["lambda"]
    lam_i = float(lam[i]) if isinstance(lam, (list, tuple, np.ndarray)) else float(lam)
    delta = params["delta"]
    delta_i = float(delta[i]) if isinstance(delta, (list, tuple, np.ndarray)) else float(delta)
    ups = derived["Upsilon"][i]
    return FollowerSignals(
        t=t, robot=robot,
        following=mode_intervals(t, mode, "following"), rendezvous=rdv,
        avoidance=mode_intervals(t, mode, "avoidance"),
        z1=z1, z2=np.asarray(sig["z2"], float)[:, i],
        eps_f=np.abs(np.asarray(sig["eps_f"], float)[:, i]), eps_rdv=eps_rdv,
        gamma=np.abs(np.asarray(sig["gamma"], float)[:, i]),
        clearance=np.asarray(sig["clearance"], float)[:, i],
        rdv_t1=t1s, params=params, delta=delta_i, Delta=float(derived["Delta"][i]), lam=lam_i,
        Upsilon=float("nan") if ups is None else float(ups),
        t_ca_v_max=float(derived["t_ca"]) * float(params["v_max"]), tol=tol)


def evaluate(t, sig: dict, labels: Sequence[str], params: dict, derived: dict, *,
             tolerances: Tolerances, bounds: Sequence[Bound] = BOUNDS) -> list[Check]:
    """Evaluate every bound for every follower on given signals.

    Parameters
    ----------
    t : array_like, shape (n,)
        Hybrid time axis [s] (jump instants repeated).
    sig : dict
        ``formation_model.signals(trace)``: ``z1``, ``eps_f``, ``eps_rdv``,
        ``gamma`` (``nan`` where nobody takes part), ``z2``, ``clearance``
        (n, n_f); ``mode`` (n, n_f) str.
    labels : sequence of str, length n_f
        Follower labels.
    params : dict
        Run parameters (``trace.params``).
    derived : dict
        ``proofs.check(...).derived``: ``t_ca`` [s], ``Delta`` [m],
        ``Upsilon`` [-] per follower (``None`` where undefined).
    tolerances : Tolerances
        Comparison tolerances (:func:`reports.checks.tolerances_for`).
    bounds : sequence of Bound, optional
        Which bounds (default: all, :data:`BOUNDS`).

    Returns
    -------
    list of Check
        Per follower (in ``labels`` order), the bounds in ``bounds`` order.
    """
    return [b.check(f) for f in followers_of(t, sig, labels, params, derived, tolerances=tolerances)
            for b in bounds]


def followers_of(t, sig: dict, labels: Sequence[str], params: dict, derived: dict, *,
                 tolerances: Tolerances) -> list[FollowerSignals]:
    """What the bounds of each follower are evaluated on (:func:`evaluate`'s arguments).

    Returns
    -------
    list of FollowerSignals
        In ``labels`` order.
    """
    t = np.asarray(t, float)
    return [_follower(t, sig, i, lab, params, derived, tolerances) for i, lab in enumerate(labels)]


def margins(followers: Sequence[FollowerSignals], bounds: Sequence[Bound] = BOUNDS) -> list[list[tuple]]:
    """``(holds, margin)`` of every bound for each follower, without the checks.

    What a campaign's row keeps of a bound: ``(c.holds, c.margin)`` of
    ``c = b.check(f)``, the same values. The bounds declared by an
    :class:`Upper` are reduced together, every follower and bound in one
    pass (the checks one by one, ``evaluate``, take ~10 ms of CPU a 60 s
    ``paper`` run, this ~5 ms; issue 19): the margin is the smallest ``bound - value``
    over the checked samples (``-inf`` where the signal is not finite, or
    the difference not a number), and the bound holds when it is not below
    ``-atol``. The smallest of several zeros is the first in time, as in
    ``check_upper_bound`` (its sign is then the one shown; a run's first
    sample is often the maximum of Conjecture 5's ``conj5_z1``, margin 0).
    The bounds without an :class:`Upper` are checked.

    Parameters
    ----------
    followers : sequence of FollowerSignals
        Of one run or several (:func:`followers_of`).
    bounds : sequence of Bound, optional
        Which bounds (default: all, :data:`BOUNDS`).

    Returns
    -------
    list of list of tuple
        Per follower, per bound (in ``bounds`` order), ``(holds, margin)``:
        ``bool`` and ``float``, or ``(None, None)`` where the bound never applied.
    """
    out = [[(None, None)] * len(bounds) for _ in followers]
    values, levels, groups = [], [], []
    for fi, f in enumerate(followers):
        for bi, b in enumerate(bounds):
            if b.upper is None:
                c = b.check(f)
                out[fi][bi] = (c.holds, c.margin)
                continue
            u = b.upper(f)
            if not u.intervals:
                continue
            idx, visit, _ = _windows(f.t, u.intervals)
            level = _bound_values(u.bound, f.t, u.intervals, idx, visit)
            if u.valid is not None:
                keep = u.valid[idx]
                idx, level = idx[keep], level[keep]
            if idx.size:
                values.append(u.value[idx])
                levels.append(level)
                groups.append((fi, bi, u.atol, f.t[idx]))
    if not groups:
        return out
    m = upper_margin(np.concatenate(levels), np.concatenate(values))
    starts = np.cumsum([0] + [v.size for v in values[:-1]])
    for (fi, bi, atol, ts), start, w in zip(groups, starts, np.minimum.reduceat(m, starts)):
        if w == 0.0:
            # +0 or -0: the first zero in time, ties in the order of the windows (check_upper_bound's stable sort)
            seg = m[start:start + ts.size]
            zeros = np.flatnonzero(seg == 0.0)
            w = seg[zeros[np.argmin(ts[zeros])]]
        out[fi][bi] = (bool(w >= -atol), float(w))
    return out


def evaluate_trace(trace, signals: dict | None = None, derived: dict | None = None, *,
                   tolerances: Tolerances | None = None) -> list[Check]:
    """Every bound for every follower of a trace of ``formation_model.simulate_scenario``.

    The one call campaigns make per run.  Each result has ``id``,
    ``robot``, ``holds`` (``None`` when the bound never applied),
    ``margin`` (``None`` then) and ``robustness`` (the margin, ``+inf``
    when it never applied), see :class:`reports.checks.Check`.

    Parameters
    ----------
    trace : hybrid.Trace
        With ``trace.params`` the run record (parameters and ``variants``).
    signals : dict, optional
        ``formation_model.signals(trace)`` if already computed.
    derived : dict, optional
        ``proofs.check(trace.params, variants).derived`` if already computed
        (else computed without lemmas or feasibility search, about 1 ms).
    tolerances : Tolerances, optional
        Default: :func:`reports.checks.tolerances_for` of the trace's semantics.

    Returns
    -------
    list of Check
        Per follower (``trace.agents`` order), the bounds of :data:`BOUNDS`;
        empty for a trace without samples.
    """
    if trace.t.size == 0:
        return []
    if signals is None:
        from formation_model import signals as _signals

        signals = _signals(trace)
    if derived is None:
        import proofs

        derived = proofs.check(trace.params, trace.params.get("variants"), lemmas=False,
                               feasibility=False).derived
    tol = tolerances_for(trace.semantics) if tolerances is None else tolerances
    return evaluate(trace.t, signals, list(trace.agents), trace.params, derived, tolerances=tol)


def robustness(checks: Sequence[Check], bound_id: str, follower_index: int) -> float:
    """Signed margin of bound ``bound_id`` for the follower at ``follower_index``.

    Parameters
    ----------
    checks : sequence of Check
        From :func:`evaluate` or :func:`evaluate_trace`.
    bound_id : str
        A registered id (:func:`get`).
    follower_index : int
        0-based index into the followers, in the order of ``checks``.

    Returns
    -------
    float
        Negative when violated; ``+inf`` when the bound never applied.

    Raises
    ------
    KeyError
        Unknown bound id.
    IndexError
        No such follower in ``checks``.
    """
    get(bound_id)
    mine = [c for c in checks if c.id == bound_id]
    if not 0 <= follower_index < len(mine):
        raise IndexError(f"follower_index {follower_index} out of range: {len(mine)} follower(s) checked")
    return mine[follower_index].robustness


def markdown_table(bounds: Sequence[Bound] = BOUNDS) -> str:
    """The table of bounds (README, report) generated from the registry.

    Returns
    -------
    str
        A GitHub-flavoured Markdown table: id, equation, where it applies,
        signal, bound, units.
    """
    rows = ["| id | equation | applies | signal | bound | units |", "|---|---|---|---|---|---|"]
    rows += [f"| `{b.id}` | {b.equation} | {b.applies} | `{b.signal}` | {_cell(b.bound)} | {b.units} |"
             for b in bounds]
    return "\n".join(rows)


def _cell(text: str) -> str:
    """A table cell: ``|`` (absolute values in the bounds) escaped so it does not split the cell."""
    return text.replace("|", "\\|")
