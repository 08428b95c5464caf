"""U1, the following control (section 3.2, eq. 10-12).

With ``eps_f = theta_L - theta_i`` (eq. 9) and ``C_alpha = cos(alpha_i -
theta_L)``:

    omega_i = (omega_L_hat + [K_f |eps_f| + rho_f + rho_0] sign(eps_f)) / den   (eq. 10)
    v_i     = zeta(z_1i) sign(C_alpha) (eta_bar + d_max v_L_hat) / den + v_L_hat
              if eps_f = 0, else 0                                            (eq. 12)

with ``zeta`` of section 3.2 and ``den``, ``rho_0`` given by the
``denominator`` variant (:mod:`formation_model.variants`).

The two ``sign()`` terms are discontinuity surfaces of the ``following``
location: ``sin(eps_f)`` (zero at ``eps_f = 0`` and, repelling, at
``eps_f = +-pi``) and ``C_alpha``. The functions here take their sides
``sigma`` instead of computing ``sign()``; "``v_i`` if ``eps_f = 0``" reads
"``|sigma_eps| < 1``": strictly inside ``(-1, 1)``, i.e. while sliding on
``eps_f = 0`` in continuous time, and within the stated tolerance of the
surface (``sigma = 0``) in sampled-data time.

References
----------
Guerra et al. 2015, eq. (9)-(12) and the definition of ``zeta``.
"""

import numpy as np

__all__ = ["zeta", "denominator", "rho_0", "following_control"]


def zeta(z1, delta, delta_tilde):
    """Ramp ``zeta(z_1)`` of section 3.2.

    Parameters
    ----------
    z1 : ndarray
        Distance to the leader [m].
    delta, delta_tilde : ndarray or float
        ``delta < delta_tilde`` [m].

    Returns
    -------
    ndarray
        0 below ``delta``, 1 above ``delta_tilde``, linear in between.
    """
    return np.clip((z1 - delta) / (delta_tilde - delta), 0.0, 1.0)


def denominator(d_min, variant):
    """Denominator of eq. 10, 12, 13, 16 and 19.

    Parameters
    ----------
    d_min : float
        Lower disturbance bound, ``-1 < d_min``.
    variant : {'literal', 'corrected'}
        ``1 - d_min`` as printed, or ``1 + d_min`` (the worst-case gain of
        ``1 + d_{k,i}``); see :mod:`formation_model.variants`.

    Returns
    -------
    float
    """
    return 1.0 - d_min if variant == "literal" else 1.0 + d_min


def rho_0(omega_hat, d_min, d_max, eta_bar, variant):
    """``rho_0`` of eq. 10.

    Parameters
    ----------
    omega_hat : ndarray
        ``omega_L_hat`` [rad/s].
    d_min, d_max, eta_bar : float
    variant : {'literal', 'corrected'}
        ``literal``: ``|omega_hat|^((d_max - d_min)/(1 - d_min)) + eta_bar``
        (a power, as typeset); ``corrected``: ``|omega_hat| (d_max -
        d_min)/(1 + d_min) + eta_bar`` (the product the proof needs).

    Returns
    -------
    ndarray
        [rad/s]
    """
    if variant == "literal":
        return np.abs(omega_hat) ** ((d_max - d_min) / (1.0 - d_min)) + eta_bar
    return np.abs(omega_hat) * ((d_max - d_min) / (1.0 + d_min)) + eta_bar


def following_control(eps_f, sigma_eps, sigma_C, z1, v_hat, omega_hat, *, K_f, rho_f, eta_bar,
                      d_min, d_max, delta, delta_tilde, variant):
    """U1 of eq. 12 for many followers.

    Parameters
    ----------
    eps_f : ndarray, shape (n,)
        ``theta_L - theta_i`` wrapped to ``[-pi, pi)`` [rad].
    sigma_eps, sigma_C : ndarray, shape (n,)
        Sides of the surfaces ``sin(eps_f)`` and ``C_alpha`` (they replace
        ``sign(eps_f)`` and ``sign(C_alpha)``).
    z1 : ndarray, shape (n,)
        Distance to the leader [m].
    v_hat, omega_hat : ndarray, shape (n,)
        Differentiator estimates of ``v_L`` [m/s] and ``omega_L`` [rad/s].
    K_f, rho_f, eta_bar, d_min, d_max : float
    delta, delta_tilde : ndarray, shape (n,)
        ``zeta`` thresholds [m].
    variant : {'literal', 'corrected'}
        The ``denominator`` variant.

    Returns
    -------
    v, omega : ndarray, shape (n,)
        [m/s], [rad/s].

    References
    ----------
    Guerra et al. 2015, eq. (10) and (12).
    """
    den = denominator(d_min, variant)
    omega = (omega_hat + (K_f * np.abs(eps_f) + rho_f + rho_0(omega_hat, d_min, d_max, eta_bar, variant))
             * sigma_eps) / den
    v_on = zeta(z1, delta, delta_tilde) * sigma_C * ((eta_bar + d_max * v_hat) / den) + v_hat
    v = np.where(np.abs(sigma_eps) < 1.0, v_on, 0.0)
    return v, omega
