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

Discontinuity surfaces of the ``avoidance`` location: ``sin(gamma_i)`` for
``sign(gamma_i)`` (zero at ``gamma_i = 0`` and, repelling, at ``+-pi``) and
the gate ``cos(gamma_i) - cos(k pi)`` (positive where ``|gamma_i| <= k pi``),
entering affinely as ``v_i = v_max (1 + sigma_gate)/2`` like the rendezvous
gate.

References
----------
Guerra et al. 2015, eq. (3), (18)-(20), Remark 4.
"""

import numpy as np

from .following import denominator

__all__ = ["avoidance_control", "z2"]


def avoidance_control(sigma_gamma, sigma_gate, d_c, *, v_max, rho_2, d_min, d_max, omega_max, variant,
                      state_terms=None):
    """U3 of eq. 19 for many followers.

    Parameters
    ----------
    sigma_gamma : ndarray, shape (n,)
        Side of ``sin(gamma_i)`` (replaces ``sign(gamma_i)``).
    sigma_gate : ndarray, shape (n,)
        Side of ``cos(gamma_i) - cos(k pi)``.
    d_c : ndarray, shape (n,)
        Distance to the meeting point [m], ``> 0``.
    v_max, rho_2, d_min, d_max : float or ndarray, shape (n,)
        Per follower when the followers come from several runs of a batch.
    omega_max : float or ndarray, shape (n,)
        Saturation of ``omega_i`` [rad/s].
    variant : {'literal', 'corrected'} or ndarray of str, shape (n,)
        The ``denominator`` variant.
    state_terms : dict, optional
        Scratch space shared by calls at one state and one set of
        followers, as in :func:`formation_model.following.following_control`:
        the gain of ``omega_i``, which does not depend on the sides, is
        computed on the first call and reused.

    Returns
    -------
    v, omega : ndarray, shape (n,)
        [m/s], [rad/s].

    References
    ----------
    Guerra et al. 2015, eq. (19).
    """
    gain = None if state_terms is None else state_terms.get("U3")
    if gain is None:
        with np.errstate(divide="ignore"):
            rho_ca = v_max * (1.0 + d_max) / d_c
        gain = np.minimum((rho_ca + rho_2) / denominator(d_min, variant), omega_max)
        if state_terms is not None:
            state_terms["U3"] = gain
    v = (0.5 * v_max) * (1.0 + sigma_gate)
    return v, -gain * sigma_gamma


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
