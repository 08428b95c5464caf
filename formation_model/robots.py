"""The followers: unicycles with multiplicative input disturbances (eq. 1).

    x_i'     = cos(theta_i) (1 + d_{1,i}) v_i,
    y_i'     = sin(theta_i) (1 + d_{1,i}) v_i,
    theta_i' = (1 + d_{2,i}) omega_i,

with ``-1 < d_min <= d_{k,i} <= d_max`` (see
:mod:`formation_model.disturbance`).

The formula is written once, for one robot in floats (:func:`unicycle`,
compiled with numba, :mod:`formation_model.scalar`); the model integrates it
through :func:`formation_model.kernels.plant_kernel`.

References
----------
Guerra et al. 2015, eq. (1).
"""

import math

from .scalar import compiled

__all__ = ["unicycle"]


@compiled
def unicycle(theta, v, omega, d1, d2):
    """Right-hand side of eq. 1 for one robot.

    Parameters
    ----------
    theta : float
        Heading [rad].
    v, omega : float
        Inputs [m/s], [rad/s].
    d1, d2 : float
        Input disturbances [-].

    Returns
    -------
    dx, dy, dtheta : float
        [m/s, m/s, rad/s].
    """
    speed = (1.0 + d1) * v
    return math.cos(theta) * speed, math.sin(theta) * speed, (1.0 + d2) * omega
