"""Homogeneous finite-time differentiator of section 3.1.

For a measured signal ``f`` the differentiator is

    xi_1' = -alpha |e|^0.75 sign(e) + xi_2,
    xi_2' = -beta  |e|^0.5  sign(e),        e = xi_1 - f,

and ``f_hat' = xi_2`` estimates ``f'``. Each follower runs one copy on each of
``x_L``, ``y_L`` and the unwrapped ``theta_L`` (three channels), and forms

    v_L_hat = sqrt(x_L_hat'^2 + y_L_hat'^2),   omega_L_hat = theta_L_hat'.

The powers are continuous at ``e = 0`` (exponents ``> 0``), so these are not
discontinuity surfaces; the states ``xi_1, xi_2`` are part of the simulated
state.

The gains ``alpha``, ``beta`` are not given in the paper; the scenario chooses
them.

References
----------
Guerra et al. 2015, section 3.1; Perruquetti, Floquet, Moulay, IEEE TAC
53(1), 2008.
"""

import numpy as np

__all__ = ["differentiator_rhs", "leader_velocity_estimates"]


def differentiator_rhs(xi1, xi2, f, alpha, beta):
    """Right-hand side of the differentiator (section 3.1).

    Parameters
    ----------
    xi1, xi2 : ndarray
        Differentiator states, e.g. of shape (3, n): rows the channels
        ``x_L, y_L, theta_L``, columns the followers. The law is elementwise,
        so any layout works.
    f : ndarray
        Measured signals ``(x_L, y_L, theta_L)`` [m, m, rad], broadcastable
        to ``xi1`` (shape (3, 1) for the layout above).
    alpha, beta : float
        Gains [m^0.25/s, m^0.5/s^2 for the position channels].

    Returns
    -------
    dxi1, dxi2 : ndarray, shape of ``xi1``
    """
    e = xi1 - f
    a = np.abs(e)
    s = np.sign(e)
    sqrt_a = np.sqrt(a)
    # |e|^0.75 = sqrt(|e|) * sqrt(sqrt(|e|)): two square roots are cheaper than a power.
    return -alpha * s * sqrt_a * np.sqrt(sqrt_a) + xi2, -beta * s * sqrt_a


def leader_velocity_estimates(xi2):
    """``v_L_hat`` and ``omega_L_hat`` from the differentiator outputs.

    Parameters
    ----------
    xi2 : ndarray, shape (3, n)
        Estimated derivatives ``(x_L', y_L', theta_L')``.

    Returns
    -------
    v_L_hat, omega_L_hat : ndarray, shape (n,)
        [m/s], [rad/s].

    References
    ----------
    Guerra et al. 2015, section 3.1 (``v_L_hat = sqrt(x_hat'^2 + y_hat'^2)``,
    ``omega_L_hat = theta_hat'``).
    """
    return np.hypot(xi2[0], xi2[1]), xi2[2]
