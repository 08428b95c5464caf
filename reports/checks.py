"""The paper's bounds checked against a simulated trace, follower by follower.

Each check names the equation it comes from and is evaluated only where the
paper claims it (docs: issue 5, DESIGN.md section 5):

==========================  ==================  =====================================
id                          equation            where it applies
==========================  ==================  =====================================
``eq11_eps_f_envelope``     eq. 11              each visit to ``following``, from
                                                its activation on
``eq15_eps_rdv_envelope``   eq. 15              each visit to ``rendezvous``
``eq17_z1_envelope``        eq. 17              each visit to ``rendezvous``
``lemma2_T_rdv``            Lemma 2, item 3     each visit to ``rendezvous``:
                                                ``z_1i <= delta_i`` within ``T_rdv``
``following_z1_le_Delta``   after eq. 12        each visit to ``following``
``eq20_gamma_envelope``     eq. 20              each visit to ``avoidance``
``z2_le_Upsilon``           section 3.4,        each visit to ``avoidance``
                            Conjecture 5
``conj5_z1``                Conjecture 5        the whole run
``conj5_z2``                Conjecture 5        the whole run
``lambda_gt_tca_vmax``      section 3.4         parameters (whole run)
``min_separation``          section 3.4         the whole run: distance to the
                                                nearest robot or obstacle
                                                ``>= lambda_i - t_ca v_max``
==========================  ==================  =====================================

Envelopes and derived quantities come from :mod:`proofs` (its numeric
twins); this module only decides where they apply and compares.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from proofs import bounds as pbounds
from proofs import envelopes as penv

from .bounds import BoundResult, check_deadline, check_parameter, check_upper_bound
from .intervals import ModeInterval, mode_intervals

__all__ = ["Check", "Tolerances", "tolerances_for", "run_checks", "summary_numbers"]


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


@dataclass(frozen=True)
class Tolerances:
    """Absolute tolerances of the comparisons.

    Attributes
    ----------
    angle : float
        On angle envelopes [rad].  In sampled semantics this is the
        semantics' ``surface_tol``, the tolerance that stands for
        ``eps_f = 0`` there (DESIGN.md section 2).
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


def _per(params: dict, key: str, i: int) -> float:
    v = params[key]
    return float(v[i]) if isinstance(v, (list, tuple, np.ndarray)) else float(v)


def run_checks(
    t,
    sig: dict,
    labels: Sequence[str],
    params: dict,
    derived: dict,
    tol: Tolerances,
) -> list[Check]:
    """Check every bound of the module table for every follower.

    Parameters
    ----------
    t : array_like, shape (n,)
        Hybrid time axis of the trace [s] (jump instants repeated).
    sig : dict
        ``formation_model.signals(trace, scenario)``: ``z1``, ``eps_f``,
        ``eps_rdv``, ``gamma`` (``nan`` where no robot takes part in an
        avoidance), ``z2``, ``clearance`` (distance to the nearest other
        robot, leader included, or obstacle) (n, n_f) [m, rad, -]; ``mode``
        (n, n_f) str.
    labels : sequence of str, length n_f
        Follower labels.
    params : dict
        Scenario parameters (docs/interfaces.md).
    derived : dict
        ``proofs.check(...).derived``: ``t_ca`` [s], ``Delta`` [m] and
        ``Upsilon`` [-] per follower.
    tol : Tolerances
        Comparison tolerances.

    Returns
    -------
    list of Check
        In the order: per follower, the bounds of the module table.
    """
    t = np.asarray(t, float)
    p = params
    t_ca = float(derived["t_ca"])
    v_max = float(p["v_max"])
    nearest = np.asarray(sig["clearance"], float)
    span = (float(t[0]), float(t[-1]))
    whole = [span]
    out: list[Check] = []

    def add(result: BoundResult, value, bound, ivs, **meta):
        out.append(Check(result.labelled(**meta), value, bound, list(ivs)))

    for i, lab in enumerate(labels):
        mode = np.asarray(sig["mode"])[:, i]
        fol = mode_intervals(t, mode, "following")
        rdv = mode_intervals(t, mode, "rendezvous")
        avo = mode_intervals(t, mode, "avoidance")
        z1 = np.asarray(sig["z1"], float)[:, i]
        z2 = np.asarray(sig["z2"], float)[:, i]
        eps_f = np.abs(np.asarray(sig["eps_f"], float)[:, i])
        eps_rdv = np.abs(np.asarray(sig["eps_rdv"], float)[:, i])
        gamma = np.abs(np.asarray(sig["gamma"], float)[:, i])
        gamma_ok = np.isfinite(gamma)
        delta_i = _per(p, "delta", i)
        Delta_i = float(derived["Delta"][i])
        lambda_i = _per(p, "lambda", i)
        # proofs.check gives None where 1 + lambda_i - t_ca v_max <= 0.
        ups = derived["Upsilon"][i]
        Upsilon_i = float("nan") if ups is None else float(ups)
        ups_ok = bool(np.isfinite(Upsilon_i))

        # eq. 11: restarted at each activation of U1 with eps0 = eps_f(t0).
        def env11(ts, iv: ModeInterval, e=eps_f):
            return penv.eps_f_envelope(ts, iv.start, e[iv.first], p["K_f"], p["rho_f"])

        add(check_upper_bound(t, eps_f, env11, fol, atol=tol.angle), eps_f, env11, fol,
            id="eq11_eps_f_envelope", equation="eq. 11", robot=lab,
            meaning="|eps_f| below the following-orientation envelope from each activation of U1")

        def env15(ts, iv: ModeInterval, e=eps_rdv):
            return penv.eps_rdv_envelope(ts, iv.start, e[iv.first], p["K_rdv"], p["rho_rdv"])

        add(check_upper_bound(t, eps_rdv, env15, rdv, atol=tol.angle), eps_rdv, env15, rdv,
            id="eq15_eps_rdv_envelope", equation="eq. 15", robot=lab,
            meaning="|eps_rdv| below the rendezvous-orientation envelope from each activation of U2")

        # eq. 17 needs t1, the first instant of the visit with
        # |eps_rdv| <= kappa pi/2 (end of the orientation phase).
        t1s = {}
        gate = float(p["kappa"]) * np.pi / 2
        for iv in rdv:
            idx = np.arange(iv.first, iv.last + 1)
            ok = idx[eps_rdv[idx] <= gate]
            t1s[iv.first] = (float(t[ok[0]]), float(z1[ok[0]])) if ok.size else (np.inf, float(z1[iv.first]))

        def env17(ts, iv: ModeInterval, z=z1):
            t1, z1_t1 = t1s[iv.first]
            return penv.z1_rdv_envelope(ts, iv.start, t1, z[iv.first], z1_t1, p["v_L_max"],
                                        p["K_rdv"], p["rho_rdv"], p["rho_1"])

        add(check_upper_bound(t, z1, env17, rdv, atol=tol.distance), z1, env17, rdv,
            id="eq17_z1_envelope", equation="eq. 17", robot=lab,
            meaning="z_1i below the rendezvous distance envelope from each activation of U2")

        # Lemma 2, item 3: T_rdv = (z1(t1) - delta_i)/rho_1 + T_rdv_bar; a
        # visit that never ends its orientation phase uses the worst case
        # z1(t1) <= z1(t0) + v_L_max T_rdv_bar of eq. 17.
        durations = []
        for iv in rdv:
            t1, z1_t1 = t1s[iv.first]
            if np.isfinite(t1):
                durations.append(float(pbounds.T_rdv(z1_t1, delta_i, p["rho_1"], p["K_rdv"], p["rho_rdv"])))
            else:
                durations.append(float(pbounds.T_rdv_worst(z1[iv.first], delta_i, p["rho_1"], p["K_rdv"],
                                                           p["rho_rdv"], p["v_L_max"])))
        add(check_deadline(t, z1 <= delta_i + tol.distance, rdv, durations), z1, None, rdv,
            id="lemma2_T_rdv", equation="Lemma 2", robot=lab,
            meaning="z_1i reaches delta_i within T_rdv of each activation of U2 (margin in s)")

        add(check_upper_bound(t, z1, Delta_i, fol, atol=tol.distance), z1, Delta_i, fol,
            id="following_z1_le_Delta", equation="after eq. 12", robot=lab,
            meaning="z_1i <= Delta_i while following")

        # eq. 20 from gamma0 = gamma(t0); gamma is undefined (nan) while no
        # robot takes part, and such samples are not checked.  Should it be
        # undefined at the activation itself, the envelope starts at the
        # first sample of the visit where it is defined.
        def env20(ts, iv: ModeInterval, g=gamma, ok=gamma_ok):
            idx = np.arange(iv.first, iv.last + 1)
            idx = idx[ok[idx]]
            if not idx.size:
                return np.full(ts.shape, np.inf)
            return penv.gamma_envelope(ts, t[idx[0]], g[idx[0]], p["rho_2"])

        n_undef = int(sum((~gamma_ok[iv.first:iv.last + 1]).sum() for iv in avo))
        add(check_upper_bound(t, gamma, env20, avo, atol=tol.angle, valid=gamma_ok), gamma, env20, avo,
            id="eq20_gamma_envelope", equation="eq. 20", robot=lab,
            meaning="|gamma_i| below the avoidance-orientation envelope from each activation of U3",
            detail=f"{n_undef} sample(s) in avoidance without participants (gamma undefined) not checked"
            if n_undef else "")

        undefined = "Upsilon_i undefined: 1 + lambda_i - t_ca v_max <= 0 (section 3.4 condition fails)"
        if ups_ok:
            add(check_upper_bound(t, z2, Upsilon_i, avo, atol=tol.distance), z2, Upsilon_i, avo,
                id="z2_le_Upsilon", equation="Conjecture 5", robot=lab,
                meaning="z_2i <= Upsilon_i during avoidance")
        else:
            add(check_upper_bound(t, z2, Upsilon_i, []), z2, None, [], id="z2_le_Upsilon",
                equation="Conjecture 5", robot=lab, meaning="z_2i <= Upsilon_i during avoidance",
                detail=undefined)

        z1_lim = float(penv.z1_bound(z1[0], Delta_i))
        add(check_upper_bound(t, z1, z1_lim, whole, atol=tol.distance), z1, z1_lim, whole,
            id="conj5_z1", equation="Conjecture 5", robot=lab,
            meaning="|z_1i(t)| <= max(Delta_i, |z_1i(0)|) for all t")

        if ups_ok:
            z2_lim = float(penv.z2_bound(z2[0], Upsilon_i))
            add(check_upper_bound(t, z2, z2_lim, whole, atol=tol.distance), z2, z2_lim, whole,
                id="conj5_z2", equation="Conjecture 5", robot=lab,
                meaning="|z_2i(t)| <= max(Upsilon_i, |z_2i(0)|) for all t")
        else:
            add(check_upper_bound(t, z2, np.nan, []), z2, None, [], id="conj5_z2", equation="Conjecture 5",
                robot=lab, meaning="|z_2i(t)| <= max(Upsilon_i, |z_2i(0)|) for all t", detail=undefined)

        clearance = lambda_i - t_ca * v_max
        add(check_parameter(lambda_i, t_ca * v_max, *span), None, None, whole,
            id="lambda_gt_tca_vmax", equation="section 3.4", robot=lab,
            meaning="lambda_i > t_ca v_max: no collision during the avoidance orientation phase (margin in m)",
            detail=f"lambda_i = {lambda_i:.6g} m, t_ca v_max = {t_ca * v_max:.6g} m")

        sep_bound = max(clearance, 0.0)
        add(check_upper_bound(t, -nearest[:, i], -sep_bound, whole, atol=tol.distance), nearest[:, i],
            sep_bound, whole, id="min_separation", equation="section 3.4", robot=lab,
            meaning="distance to the nearest robot or obstacle >= lambda_i - t_ca v_max (margin in m)",
            detail=("guaranteed clearance lambda_i - t_ca v_max "
                    + (f"= {clearance:.6g} m" if clearance > 0 else
                       f"= {clearance:.6g} m <= 0: no clearance is guaranteed, checked against 0 (contact)"))
            + f"; closest approach {float(nearest[:, i].min()):.6g} m")
    return out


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
    n_r = x.shape[1]
    d = np.hypot(x[:, :, None] - x[:, None, :], y[:, :, None] - y[:, None, :])
    d[:, np.arange(n_r), np.arange(n_r)] = np.inf
    per_t = d.reshape(len(t), -1).min(axis=1)
    k = int(np.argmin(per_t))
    obstacles = np.asarray(obstacles, float).reshape(-1, 2)
    if len(obstacles):
        do = np.hypot(x[:, :, None] - obstacles[None, None, :, 0], y[:, :, None] - obstacles[None, None, :, 1])
        mo = float(do.min())
    else:
        mo = None
    return {"min_separation": float(per_t[k]), "min_separation_t": float(t[k]), "min_obstacle_distance": mo}

