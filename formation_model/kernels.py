"""The loops over runs and followers that evaluate the model's formulas, compiled by numba when it is there.

Every per-follower formula has one definition, a function of floats in the
module of its concept (docs/design.md §8): the plant in
:func:`formation_model.robots.unicycle` and
:func:`formation_model.differentiator.differentiator`, the laws in
:func:`formation_model.following.u1`, :func:`formation_model.rendezvous.u2`
(three readings) and :func:`formation_model.avoidance.u3`, the surfaces of
each location next to its law, the bearing and ``wrap`` in
:mod:`formation_model.geometry`. This module only loops: over the runs of
a batch and the followers of a run, reading each follower's mode and
parameters.

Why scalar loops and not numpy over followers (measured for issue 18,
``control`` at a fresh state): for one ``paper`` run the numpy path took
88 us a call, the loop 63 us uncompiled and 15 us compiled; for 1000 runs
numpy took 0.80 ms, the loop 23 ms uncompiled and 0.42 ms compiled. For a
single run numpy's per-call overhead, not the arithmetic, sets the cost;
for batches the compiled loop wins, and numba is a core dependency. Without
numba, or with ``FORMATION_NUMBA=0``, the same functions run as plain
Python with the same bits (:mod:`formation_model.scalar`), a fallback that
is slow for large batches (200 runs of 10 s: 38 s against 0.7 s compiled).
tests/formation_model/test_kernels.py runs each kernel both ways and the
whole ``paper`` trace with numba on and off.

:data:`rk4_kernel` is a whole RK4 step of the plant over one sample (for
``hybrid.System(plant_step=...)``): the engine's four plant calls
(:func:`hybrid.rk4_step`) bit for bit in one call.

References
----------
Guerra et al. 2015, eq. (1)-(3), (10)-(19), sections 3.1 and 3.4.
"""

import math

import numpy as np

from . import avoidance, following, rendezvous
from .constants import VARIANTS
from .differentiator import differentiator, leader_velocity_scalar
from .geometry import leader_relative_scalar, meeting_bearing, wrap_scalar
from .robots import unicycle
from .scalar import ENABLED, compiled

__all__ = ["plant_kernel", "rk4_kernel", "laws_kernel", "meeting_finish_kernel", "positions_kernel",
           "bearing_kernel", "surfaces_kernel", "ENABLED", "LAW_PARAMS", "LAW_CODES", "FOLLOWING",
           "RENDEZVOUS", "AVOIDANCE", "KERNELS"]

#: Location indices in the order of formation_model.model.LOCATIONS, which
#: imports them from here (this module cannot import the model, which imports it).
FOLLOWING, RENDEZVOUS, AVOIDANCE = 0, 1, 2
#: Columns of the ``prm`` array of :func:`laws_kernel` (per run).
LAW_PARAMS = ("K_f", "rho_f", "eta_bar", "d_min", "d_max", "rho_rdv", "K_rdv", "omega_max", "v_max", "rho_2")
#: Columns of the ``codes`` array of :func:`laws_kernel`: each variant the
#: laws read, with its readings; a code is the index of the reading in
#: :data:`formation_model.constants.VARIANTS`.
LAW_CODES = tuple((key, VARIANTS[key]) for key in ("denominator", "rendezvous_omega", "eta_v"))
_LITERAL = VARIANTS["denominator"].index("literal")
_ETA_BOUND = VARIANTS["eta_v"].index("bound")


@compiled
def plant_kernel(X, U, d, f, alpha, beta, n):
    """``dx/dt`` of every run: eq. 1, then ``xi_1'``, ``xi_2'`` of section 3.1.

    Parameters
    ----------
    X : ndarray, shape (B, 9 n)
        States (layout of :mod:`formation_model.model`).
    U : ndarray, shape (B, 2, n) or (B, 4, n)
        ``v_i``, ``omega_i`` [m/s, rad/s] (rows 0 and 1 are read).
    d : ndarray, shape (B, 2, n)
        ``d_{1,i}``, ``d_{2,i}`` [-].
    f : ndarray, shape (1, 3 n) or (B, 3 n)
        Measured ``(x_L, y_L, theta_L)`` repeated per follower.
    alpha, beta : ndarray, shape (B,)
        Differentiator gains of each run.
    n : int
        Followers per run.

    Returns
    -------
    ndarray, shape (B, 9 n)
    """
    B = X.shape[0]
    out = np.empty((B, 9 * n))
    shared_f = f.shape[0] == 1
    for b in range(B):
        for i in range(n):
            out[b, i], out[b, n + i], out[b, 2 * n + i] = unicycle(X[b, 2 * n + i], U[b, 0, i], U[b, 1, i],
                                                                    d[b, 0, i], d[b, 1, i])
        fb = 0 if shared_f else b
        for k in range(3 * n):
            out[b, 3 * n + k], out[b, 6 * n + k] = differentiator(X[b, 3 * n + k], X[b, 6 * n + k], f[fb, k],
                                                                  alpha[b], beta[b])
    return out


@compiled
def rk4_kernel(X, U, d0, dm, d1, f0, fm, f1, alpha, beta, n, h):
    """One classical RK4 step of :func:`plant_kernel` over ``[t, t + h]`` with ``U`` held.

    The stages and their combination are the engine's
    (:func:`hybrid.rk4_step`): ``k2`` at ``X + (h/2) k1``, ``k3`` at
    ``X + (h/2) k2``, ``k4`` at ``X + h k3``, then ``X + (h/6)(((k1 + 2 k2)
    + 2 k3) + k4)``, elementwise in that order.

    Parameters
    ----------
    X, U, alpha, beta, n
        As :func:`plant_kernel`.
    d0, dm, d1 : ndarray, shape (B, 2, n)
        Disturbances at ``t``, ``t + h/2`` and ``t + h``.
    f0, fm, f1 : ndarray, shape (1, 3 n) or (B, 3 n)
        Measured leader pose at the same instants.
    h : float
        Step [s].

    Returns
    -------
    ndarray, shape (B, 9 n)
        The state at ``t + h``.
    """
    half = h / 2
    k1 = plant_kernel(X, U, d0, f0, alpha, beta, n)
    k2 = plant_kernel(X + half * k1, U, dm, fm, alpha, beta, n)
    k3 = plant_kernel(X + half * k2, U, dm, fm, alpha, beta, n)
    k4 = plant_kernel(X + h * k3, U, d1, f1, alpha, beta, n)
    return X + h / 6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@compiled
def laws_kernel(X, pose, modes, sigma, prm, codes, delta, delta_tilde, d_c, n):
    """U1, U2 and U3 of every follower by its mode (eq. 7), one run and follower at a time.

    The geometry of each follower (``z_1i``, ``alpha_i``, ``eps``,
    ``C_alpha``, ``S_alpha``, ``v_L_hat``, ``omega_L_hat``), then its law:
    :func:`~formation_model.following.u1`,
    :func:`~formation_model.rendezvous.u2` or
    :func:`~formation_model.avoidance.u3`.

    Parameters
    ----------
    X : ndarray, shape (B, 9 n)
        States.
    pose : ndarray, shape (B, 3)
        Leader pose ``x_L, y_L, theta_L`` of each run [m, m, rad].
    modes : ndarray of int, shape (B, n)
        0 following, 1 rendezvous, 2 avoidance.
    sigma : ndarray, shape (B, n, 2)
        Sides: following ``(eps_f, C_alpha)``, rendezvous ``(gate, eps_rdv)``,
        avoidance ``(gamma, gate)``.
    prm : ndarray, shape (B, len(LAW_PARAMS))
    codes : ndarray of int, shape (B, len(LAW_CODES))
    delta, delta_tilde : ndarray, shape (B, n)
        ``zeta`` thresholds [m].
    d_c : ndarray, shape (B, n)
        Distance to the meeting point [m] (read for followers in avoidance).
    n : int

    Returns
    -------
    ndarray, shape (B, 2, n)
        ``v_i`` [m/s], ``omega_i`` [rad/s].
    """
    B = X.shape[0]
    u = np.zeros((B, 2, n))
    for b in range(B):
        K_f, rho_f, eta_bar, d_min, d_max = prm[b, 0], prm[b, 1], prm[b, 2], prm[b, 3], prm[b, 4]
        rho_rdv, K_rdv, omega_max, v_max, rho_2 = prm[b, 5], prm[b, 6], prm[b, 7], prm[b, 8], prm[b, 9]
        literal = codes[b, 0] == _LITERAL
        x_L, y_L, th_L = pose[b, 0], pose[b, 1], pose[b, 2]
        for i in range(n):
            m = modes[b, i]
            s0, s1 = sigma[b, i, 0], sigma[b, i, 1]
            if m == AVOIDANCE:
                u[b, 0, i], u[b, 1, i] = avoidance.u3(s0, s1, d_c[b, i], v_max, rho_2, d_min, d_max, omega_max,
                                                      literal)
                continue
            th = X[b, 2 * n + i]
            z1, alpha = leader_relative_scalar(X[b, i], X[b, n + i], x_L, y_L)
            v_hat, omega_hat = leader_velocity_scalar(X[b, 6 * n + i], X[b, 7 * n + i], X[b, 8 * n + i])
            if m == FOLLOWING:
                u[b, 0, i], u[b, 1, i] = following.u1(wrap_scalar(th_L - th), s0, s1, z1, v_hat, omega_hat, K_f,
                                                      rho_f, eta_bar, d_min, d_max, delta[b, i], delta_tilde[b, i],
                                                      literal)
                continue
            rel = alpha - th_L
            u[b, 0, i], u[b, 1, i] = rendezvous.u2(wrap_scalar(th - alpha), s0, s1, z1, math.cos(rel), math.sin(rel),
                                                   v_hat, rho_rdv, K_rdv, eta_bar, d_min, d_max, omega_max, literal,
                                                   codes[b, 1], codes[b, 2] == _ETA_BOUND)
    return u


@compiled
def surfaces_kernel(X, pose, modes, gamma, gates, n):
    """The discontinuity surfaces of every follower's current location, ``(B, n, 2)``.

    :func:`formation_model.following.surfaces`,
    :func:`formation_model.rendezvous.surfaces` or
    :func:`formation_model.avoidance.surfaces` by the follower's mode, with
    the bearing of :func:`bearing_kernel`.

    Parameters
    ----------
    X : ndarray, shape (B, 9 n)
    pose : ndarray, shape (B, 3)
    modes : ndarray of int, shape (B, n)
    gamma : ndarray, shape (B, n)
        ``gamma_i`` (read for followers in avoidance) [rad].
    gates : ndarray, shape (B, 2)
        ``cos(kappa pi/2)`` and ``cos(k pi)`` of each run.
    n : int
    """
    B = X.shape[0]
    out = np.empty((B, n, 2))
    for b in range(B):
        x_L, y_L, th_L = pose[b, 0], pose[b, 1], pose[b, 2]
        for i in range(n):
            m = modes[b, i]
            if m == AVOIDANCE:
                out[b, i, 0], out[b, i, 1] = avoidance.surfaces(gamma[b, i], gates[b, 1])
                continue
            th = X[b, 2 * n + i]
            alpha = leader_relative_scalar(X[b, i], X[b, n + i], x_L, y_L)[1]
            if m == FOLLOWING:
                out[b, i, 0], out[b, i, 1] = following.surfaces(th_L, th, alpha)
            else:
                out[b, i, 0], out[b, i, 1] = rendezvous.surfaces(th, alpha, gates[b, 0])
    return out


@compiled
def bearing_kernel(X, pose, n):
    """``z_1i`` (eq. 2) and the bearing ``alpha_i`` of the leader, each ``(B, n)`` [m, rad]
    (:func:`formation_model.geometry.leader_relative`)."""
    B = X.shape[0]
    z1 = np.empty((B, n))
    alpha = np.empty((B, n))
    for b in range(B):
        for i in range(n):
            z1[b, i], alpha[b, i] = leader_relative_scalar(X[b, i], X[b, n + i], pose[b, 0], pose[b, 1])
    return z1, alpha


@compiled
def positions_kernel(X, pose, n):
    """Robot positions of every run, leader first: ``(B, n + 1, 2)`` [m] (copies only).

    Parameters
    ----------
    X : ndarray, shape (B, 9 n)
    pose : ndarray, shape (B, 3)
        Leader pose of each run.
    n : int
    """
    B = X.shape[0]
    P = np.empty((B, n + 1, 2))
    for b in range(B):
        P[b, 0, 0], P[b, 0, 1] = pose[b, 0], pose[b, 1]
        for i in range(n):
            P[b, i + 1, 0], P[b, i + 1, 1] = X[b, i], X[b, n + i]
    return P


@compiled
def meeting_finish_kernel(c, P, b_idx, i_idx, theta, gamma, d_c):
    """``gamma_i`` and ``d_ci`` of the participants from their meeting points,
    in place (:func:`formation_model.geometry.meeting_bearing`).

    Parameters
    ----------
    c : ndarray, shape (k, 2)
        Meeting points [m].
    P : ndarray, shape (B, N, 2)
        Positions, leader first [m].
    b_idx, i_idx : ndarray of int, shape (k,)
        Run and follower of each participant.
    theta : ndarray, shape (B, n)
        Headings [rad].
    gamma, d_c : ndarray, shape (B, n)
        Written at the participants [rad, m].
    """
    for a in range(b_idx.shape[0]):
        b, i = b_idx[a], i_idx[a]
        gamma[b, i], d_c[b, i] = meeting_bearing(c[a, 0], c[a, 1], P[b, i + 1, 0], P[b, i + 1, 1], theta[b, i])


#: Every kernel by name (the tests run each compiled and as plain Python).
KERNELS = {"plant": plant_kernel, "rk4": rk4_kernel, "laws": laws_kernel, "surfaces": surfaces_kernel,
           "bearing": bearing_kernel, "positions": positions_kernel, "meeting_finish": meeting_finish_kernel}
