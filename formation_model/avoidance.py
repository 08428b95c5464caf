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
``d_ci / (2 v_max (1 + d_max))``, shorter while a participant fades in or
out (:func:`time_scale`), vanishing at the singularity ``d_ci = 0``.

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
def time_scale(sq, radius, band, d_c, v_max, d_max):
    """Time scale of U3 [s] (``hybrid.Location(time_scale=...)``): ``d_ci /
    (2 V (1 + sum_j (d_ij + d_ci) / meeting_band))``, ``V = v_max (1 +
    d_max)``, the sum over the robots and obstacles ``j`` inside the fading
    band ``r_exit - meeting_band < d_ij < r_exit``.

    The time in which the meeting point (section 3.4) could reach the robot.
    Every robot moves at most at ``V`` (eq. 1), so an offset ``u_j = p_j -
    p_i`` changes at most at ``2 V`` and a weight ``w_j = clip((r_exit -
    d_ij) / meeting_band, 0, 1)`` at ``2 V / meeting_band`` inside the band
    (0 elsewhere). The offset of the meeting point ``c - p_i = sum_j w_j u_j
    / (1 + W)``, ``W = sum_j w_j``, then moves at most at ``2 V (W + sum_j
    (|u_j| + d_ci) / meeting_band) / (1 + W)``, below the speed this scale
    divides ``d_ci`` by: the bearing ``gamma_bar_i`` of the meeting point
    turns by at most a radian over the scale. U3 reads it through
    ``sign(gamma_i)``, its gate and the gain ``rho_ca`` of eq. 19: near
    ``d_ci = 0``, the singularity, U3 changes by O(1) over this time. Outside
    the band the scale is a distance over a speed, which falls no faster
    than time passes (``hybrid.Location``, rule 8); it drops where a
    participant enters the band, at a kink of U3 (:func:`kinks`), where
    continuous time stops and reads the scale again. Without the band's term
    the meeting point outran the scale by ``~2 r_exit / meeting_band``
    (``tests/formation_model/test_time_scale_band.py``). The scale also
    vanishes where the meeting point collapses onto a robot whose last
    participant fades out at the exit radius, where the bearing stays
    smooth: continuous time steps over such a passage once the scale is
    below its floor (``hybrid/engine.py``, Time scales).

    Parameters
    ----------
    sq : ndarray, shape (B, n, N + n_o)
        Squared distances, as :func:`kinks` reads them [m^2].
    radius, d_c : ndarray, shape (B, n)
        Participation radius and distance to the meeting point [m].
    band, v_max, d_max : ndarray, shape (B,)
        [m], [m/s], [-].

    Returns
    -------
    ndarray, shape (B, n)
        [s].
    """
    B, n, cols = sq.shape
    out = np.empty((B, n))
    for b in range(B):
        speed = 2.0 * v_max[b] * (1.0 + d_max[b])
        for i in range(n):
            rate = 1.0
            if band[b] > 0.0:
                r = radius[b, i]
                for j in range(cols):
                    if j == i + 1:
                        continue
                    d = math.sqrt(sq[b, i, j])
                    if r - band[b] < d < r:
                        rate += (d + d_c[b, i]) / band[b]
            out[b, i] = d_c[b, i] / (speed * rate)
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
