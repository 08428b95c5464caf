"""U3, the collision/obstacle avoidance control (section 3.4, eq. 19).

The follower turns away from the meeting point ``(x_c, y_c)`` (the mean of
its own position and of the robots and obstacles taking part, obstacles being
robots at rest, Remark 4; robots near the edge of the participation radius
fade in and out over ``meeting_band``, see
:meth:`formation_model.geometry.Neighbours.meeting_points`). With ``gamma_bar_i = atan2(y_c - y_i, x_c - x_i)``
and ``gamma_i = theta_i - (gamma_bar_i + pi)`` wrapped to ``[-pi, pi)``:

    v_i = v_max if |gamma_i| <= k pi, else 0
    omega_i = -[rho_ca + rho_2] sign(gamma_i) / den,   rho_ca = v_max (1 + d_max) / d_ci   (eq. 19)

``rho_ca`` takes the smallest value the paper allows (``rho_ca >= v_max (1 +
d_max)/d_ci``). As ``d_ci -> 0`` (participants symmetric about the robot, or
the last one fading out) that value is unbounded, so ``omega_i`` is
saturated at ``+-omega_max``, the followers' angular speed bound of section 2.
The output of eq. 3 is ``z_2i = max(0, (1 + Lambda_i)/(1 + d_ci) - 1)``.

Kinks (where U3 is continuous but not smooth, which continuous time stops
at): the weights of the meeting point reaching 0 and 1 (``d_ij = radius``
and ``radius - meeting_band``) and the gain reaching ``omega_max``
(:func:`saturation_margin`).

Time scale (how fast U3 may change, which bounds continuous time's steps):
the time in which the bearing of the meeting point, or while the gain is
not saturated ``d_ci``, may change by O(1) (:func:`time_scale`), vanishing
where the participants' pulls cancel, the singularity of U3.

Discontinuity surfaces of the ``avoidance`` location: ``sin(gamma_i)`` for
``sign(gamma_i)`` (zero at ``gamma_i = 0`` and, repelling, at ``+-pi``) and
the gate ``cos(gamma_i) - cos(k pi)`` (positive where ``|gamma_i| <= k pi``),
entering affinely as ``v_i = v_max (1 + sigma_gate)/2`` like the rendezvous
gate.

Each formula is written once, for one follower in floats (:func:`u3`,
:func:`surfaces`; compiled with numba, :mod:`formation_model.scalar`); the
model calls them through the loops of :mod:`formation_model.kernels`;
:func:`avoidance_control` is generated from :func:`u3` for arrays.

References
----------
Guerra et al. 2015, eq. (3), (18)-(20), Remark 4.
"""

import math

import numpy as np

from . import constants
from .geometry import participation_weight
from .scalar import compiled, divide, minimum

__all__ = ["u3", "saturation_margin", "kinks", "time_scale", "surfaces", "avoidance_control", "z2"]


@compiled
def u3(sigma_gamma, sigma_gate, d_c, v_max, rho_2, d_min, d_max, omega_max, literal):
    """U3 of eq. 19 for one follower.

    Parameters
    ----------
    sigma_gamma : float
        Side of ``sin(gamma_i)`` (replaces ``sign(gamma_i)``).
    sigma_gate : float
        Side of ``cos(gamma_i) - cos(k pi)``.
    d_c : float
        Distance to the meeting point [m], ``> 0``.
    v_max, rho_2, d_min, d_max : float
    omega_max : float
        Saturation of ``omega_i`` [rad/s].
    literal : bool
        The ``denominator`` variant is ``literal``.

    Returns
    -------
    v, omega : float
        [m/s], [rad/s].

    References
    ----------
    Guerra et al. 2015, eq. (19).
    """
    rho_ca = divide(v_max * (1.0 + d_max), d_c)
    gain = minimum((rho_ca + rho_2) / constants.denominator(d_min, literal), omega_max)
    return (0.5 * v_max) * (1.0 + sigma_gate), -gain * sigma_gamma


@compiled
def saturation_margin(d_c, v_max, rho_2, d_min, d_max, omega_max, literal):
    """Where the gain of :func:`u3` reaches its saturation, for one follower.

    ``v_max (1 + d_max) - d_c (omega_max den - rho_2)`` [m^2/s]: zero where
    ``(rho_ca + rho_2) / den = omega_max``, positive where ``omega_i`` is
    saturated; ``omega_i`` is continuous there but not smooth (a kink of
    U3, ``hybrid.Location(kinks=...)``). Written without ``rho_ca``, which
    is unbounded at ``d_c = 0``.
    """
    return v_max * (1.0 + d_max) - d_c * (omega_max * constants.denominator(d_min, literal) - rho_2)


@compiled
def kinks(sq, radius, band, d_c, v_max, rho_2, d_min, d_max, omega_max, literal):
    """The kinks of U3 of every follower (``hybrid.Location(kinks=...)``).

    For every other robot (leader first) and obstacle ``j`` of the run,
    ``radius - d_ij``, then for the same ``radius - band - d_ij`` (its
    weight in the meeting point reaching 0 and 1), then
    :func:`saturation_margin` of ``d_ci``.

    Parameters
    ----------
    sq : ndarray, shape (B, n, N + n_o)
        Squared distances (:func:`formation_model.geometry.dense_block`;
        the follower's own column ``i + 1`` is skipped) [m^2].
    radius, d_c : ndarray, shape (B, n)
        Participation radius and distance to the meeting point [m].
    band, v_max, rho_2, d_min, d_max, omega_max : ndarray, shape (B,)
        Per run.
    literal : ndarray of bool, shape (B,)
        The ``denominator`` variant is ``literal``.

    Returns
    -------
    ndarray, shape (B, n, 2 (N + n_o - 1) + 1)
        [m], [m], [m^2/s].
    """
    B, n, cols = sq.shape
    m = cols - 1
    out = np.empty((B, n, 2 * m + 1))
    for b in range(B):
        for i in range(n):
            r = radius[b, i]
            c = 0
            for j in range(cols):
                if j == i + 1:
                    continue
                d = math.sqrt(sq[b, i, j])
                out[b, i, c] = r - d
                out[b, i, m + c] = r - band[b] - d
                c += 1
            out[b, i, 2 * m] = saturation_margin(d_c[b, i], v_max[b], rho_2[b], d_min[b], d_max[b], omega_max[b],
                                                 literal[b])
    return out


@compiled
def _offset(P, O, i, j):
    """``p_j - p_i`` [m] of follower ``i`` (robot ``i + 1``) to robot ``j``
    (``j < N``, leader first) or obstacle ``j - N`` of one run."""
    N = P.shape[0]
    if j < N:
        return P[j, 0] - P[i + 1, 0], P[j, 1] - P[i + 1, 1]
    return O[j - N, 0] - P[i + 1, 0], O[j - N, 1] - P[i + 1, 1]


@compiled
def time_scale(P, O, radius, band, d_c, v_max, rho_2, d_min, d_max, omega_max, literal):
    """Time scale of U3 of every follower [s] (``hybrid.Location(time_scale=...)``).

    U3 reads the meeting point (section 3.4) through the bearing
    ``gamma_bar_i`` (``sign(gamma_i)`` and the gate of eq. 19) and, while
    its gain is not saturated at ``omega_max``, through ``rho_ca = v_max (1
    + d_max) / d_ci``; the scale is the time in which either may change by
    O(1), from the speed bound ``V = v_max (1 + d_max)`` of every robot (eq.
    1). With ``u_j = p_j - p_i``, the weights ``w_j = clip((r_exit - d_ij) /
    meeting_band, 0, 1)``, ``W = sum_j w_j`` and ``r = sum_j w_j u_j =
    (1 + W) (c - p_i)``: an offset changes at most at ``2 V``, a weight
    inside the fading band ``r_exit - meeting_band < d_ij < r_exit`` at ``2 V
    / meeting_band`` (0 elsewhere), so

        |d gamma_bar_i / dt| <= 2 V (W + sum_band |u_j x r| / (|r| meeting_band)) / |r|
        |d d_ci / dt| / d_ci <= 2 V (W + sum_band (d_ij + d_ci) / meeting_band) / ((1 + W) d_ci)

    and the scale is the inverse of the larger (the second only where the
    gain is not saturated, :func:`saturation_margin` negative). A weight
    moving along ``r`` does not turn the bearing: the last participant
    fading out, or the first fading in, leaves it smooth while ``d_ci`` and
    the saturated gain's argument vanish; beyond the participation radius
    (``W = 0``, the continuous extension of :func:`formation_model.geometry.fading_meeting`)
    the bearing is the nearest's, turning at most at ``2 V / d_nearest``.
    The scale vanishes where the participants' pulls cancel (``|r| -> 0``
    with ``W > 0``: the meeting point on the robot, ``gamma_bar_i``
    undefined), the singularity of U3. Outside the band it is a distance
    over a speed, which falls no faster than time passes (``hybrid.Location``,
    rule 8); it drops where a participant enters the band or the gain leaves
    saturation, at kinks of U3 (:func:`kinks`), where continuous time stops
    and reads the scale again. ``tests/formation_model/test_time_scale_band.py``
    holds both rates to the scale by central differences of the meeting
    point's definition: ``d_ci / (2 V)`` alone was short of the fading
    band's rate by ``~2 r_exit / meeting_band`` (in run 11 of the continuous
    evidence the meeting point moved 0.09 m in 3.3 ms and one 6 ms step left
    the trace 2835 tolerances off), and vanished at every exit, where the
    bearing is smooth.

    Parameters
    ----------
    P : ndarray, shape (B, N, 2)
        Robot positions, leader first [m].
    O : ndarray, shape (1, n_o, 2) or (B, n_o, 2)
        Obstacles, shared or per run [m].
    radius, d_c : ndarray, shape (B, n)
        Participation radius and distance to the meeting point [m].
    band, v_max, rho_2, d_min, d_max, omega_max : ndarray, shape (B,)
        Per run.
    literal : ndarray of bool, shape (B,)
        The ``denominator`` variant is ``literal``.

    Returns
    -------
    ndarray, shape (B, n)
        [s].
    """
    B, N = P.shape[0], P.shape[1]
    n, n_o = N - 1, O.shape[1]
    out = np.empty((B, n))
    for b in range(B):
        ob = 0 if O.shape[0] == 1 else b
        speed = 2.0 * v_max[b] * (1.0 + d_max[b])
        for i in range(n):
            r = radius[b, i]
            rx, ry, W, best = 0.0, 0.0, 0.0, math.inf
            for j in range(N + n_o):
                if j == i + 1:
                    continue
                dx, dy = _offset(P[b], O[ob], i, j)
                d = math.hypot(dx, dy)
                w = participation_weight(d, r, band[b])
                rx += w * dx
                ry += w * dy
                W += w
                best = min(best, d)
            if W == 0.0:
                out[b, i] = best / speed
                continue
            norm = math.hypot(rx, ry)
            if norm == 0.0:
                out[b, i] = 0.0
                continue
            turn, grow = W, W
            if band[b] > 0.0:
                for j in range(N + n_o):
                    if j == i + 1:
                        continue
                    dx, dy = _offset(P[b], O[ob], i, j)
                    d = math.hypot(dx, dy)
                    if r - band[b] < d < r:
                        turn += abs(dx * ry - dy * rx) / norm / band[b]
                        grow += (d + d_c[b, i]) / band[b]
            rate = speed * turn / norm
            if saturation_margin(d_c[b, i], v_max[b], rho_2[b], d_min[b], d_max[b], omega_max[b], literal[b]) < 0.0:
                rate = max(rate, speed * grow / ((1.0 + W) * d_c[b, i]))
            out[b, i] = 1.0 / rate
    return out


@compiled
def surfaces(gamma, cos_k):
    """The surfaces of ``avoidance`` for one follower: ``sin(gamma_i)`` and
    the gate ``cos(gamma_i) - cos(k pi)`` of eq. 19 [rad in, - out]."""
    return math.sin(gamma), math.cos(gamma) - cos_k


_u3 = np.vectorize(u3, otypes=[float, float])


def avoidance_control(sigma_gamma, sigma_gate, d_c, *, v_max, rho_2, d_min, d_max, omega_max, variant):
    """:func:`u3` over arrays of followers (broadcast), ``variant`` the
    ``denominator`` reading by name (one, or one per follower).

    Returns
    -------
    v, omega : ndarray
        [m/s], [rad/s].
    """
    return _u3(sigma_gamma, sigma_gate, d_c, v_max, rho_2, d_min, d_max, omega_max, np.asarray(variant) == "literal")


def z2(d_c, Lambda):
    """Avoidance output of eq. 3.

    Parameters
    ----------
    d_c : ndarray
        Distance to the meeting point [m] (``inf`` when nothing takes part).
    Lambda : ndarray or float
        ``Lambda_i`` [m].

    Returns
    -------
    ndarray
        ``max(0, (1 + Lambda)/(1 + d_c) - 1)``.
    """
    return np.maximum(0.0, (1.0 + Lambda) / (1.0 + d_c) - 1.0)
