"""The followers: unicycles with multiplicative input disturbances (eq. 1).

    x_i'     = cos(theta_i) (1 + d_{1,i}) v_i,
    y_i'     = sin(theta_i) (1 + d_{1,i}) v_i,
    theta_i' = (1 + d_{2,i}) omega_i,

with ``-1 < d_min <= d_{k,i} <= d_max`` (see
:mod:`formation_model.disturbance`).

References
----------
Guerra et al. 2015, eq. (1).
"""

import numpy as np

__all__ = ["unicycle_rhs"]


def unicycle_rhs(theta, v, omega, d1, d2):
    """Right-hand side of eq. 1 for many robots.

    Parameters
    ----------
    theta : ndarray, shape (n,)
        Headings [rad].
    v, omega : ndarray, shape (n,)
        Inputs [m/s], [rad/s].
    d1, d2 : ndarray, shape (n,)
        Input disturbances [-].

    Returns
    -------
    dx, dy, dtheta : ndarray, shape (n,)
        [m/s, m/s, rad/s].
    """
    speed = (1.0 + d1) * v
    return np.cos(theta) * speed, np.sin(theta) * speed, (1.0 + d2) * omega
