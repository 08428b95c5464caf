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

Each formula is written once (:func:`differentiator` for one channel in
floats, compiled with numba, :mod:`formation_model.scalar`;
:func:`leader_velocity` for floats or arrays alike); the model integrates
them through :func:`formation_model.kernels.plant_kernel`.

References
----------
Guerra et al. 2015, section 3.1; Perruquetti, Floquet, Moulay, IEEE TAC
53(1), 2008.
"""

import math

import numpy as np

from .scalar import compiled, sign

__all__ = ["differentiator", "differentiator_rhs", "leader_velocity", "leader_velocity_estimates"]


@compiled
def differentiator(xi1, xi2, f, alpha, beta):
    """Right-hand side of the differentiator (section 3.1), one channel of one follower.

    Parameters
    ----------
    xi1, xi2 : float
        Differentiator state of the channel.
    f : float
        The measured signal (``x_L``, ``y_L`` or ``theta_L``) [m or rad].
    alpha, beta : float
        Gains [m^0.25/s, m^0.5/s^2 for the position channels].

    Returns
    -------
    dxi1, dxi2 : float
    """
    e = xi1 - f
    s = sign(e)
    sqrt_a = math.sqrt(abs(e))
    # |e|^0.75 = sqrt(|e|) * sqrt(sqrt(|e|)): two square roots are cheaper than a power.
    return -alpha * s * sqrt_a * math.sqrt(sqrt_a) + xi2, -beta * s * sqrt_a


_differentiator = np.vectorize(differentiator, otypes=[float, float])


def differentiator_rhs(xi1, xi2, f, alpha, beta):
    """:func:`differentiator` over arrays (broadcast: any layout of channels and followers)."""
    return _differentiator(xi1, xi2, f, alpha, beta)


def leader_velocity(xi2_x, xi2_y, xi2_theta):
    """``v_L_hat = sqrt(x_hat'^2 + y_hat'^2)`` [m/s] and ``omega_L_hat = theta_hat'``
    [rad/s] from the differentiator outputs, floats or arrays alike
    (``np.hypot``: libm's, compiled or not)."""
    return np.hypot(xi2_x, xi2_y), xi2_theta


#: :func:`leader_velocity` compiled for the kernels (the same definition).
leader_velocity_scalar = compiled(leader_velocity)


def leader_velocity_estimates(xi2):
    """:func:`leader_velocity` of ``xi2`` of shape ``(3, ...)`` (rows the channels).

    References
    ----------
    Guerra et al. 2015, section 3.1.
    """
    return leader_velocity(xi2[0], xi2[1], xi2[2])
