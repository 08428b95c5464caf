"""U2, the rendezvous control (section 3.3, eq. 13-16).

With ``eps_rdv = theta_i - alpha_i``, ``C_alpha = cos(alpha_i - theta_L)`` and
``S_alpha = sin(alpha_i - theta_L)`` (the paper does not define ``S_alpha``;
this is the reading under which the compensation term of eq. 14 equals the
leader's part of ``alpha_i'``, namely ``-v_L sin(alpha_i - theta_L)/z_1i``):

    v_i = cos(eps_rdv) [C_alpha (v_L_hat + eta_v) + rho_rdv] / den
          if |eps_rdv| <= kappa pi/2, else 0                                  (eq. 13)
    omega_i = -(S_alpha v_L_hat + |S_alpha| eta_bar + sin(eps_rdv)[1 + d_max] v_i)/z_1i
              - rho_rdv sign(eps_rdv) - (K_rdv + [d_max - d_min]|v_i|/z_1i) eps_rdv   (eq. 14)
    omega_i = -(S_alpha v_L_hat + |S_alpha| eta_bar + sin(eps_rdv)[1 + d_max] v_i)/z_1i
              - (K_rdv + z_1i/([d_max - d_min]|v_i|)) eps_rdv                  (eq. 16)

Variants (:mod:`formation_model.variants`): ``denominator`` for ``den``,
``eta_v`` for the unknown ``eta_v``, ``rendezvous_omega`` for eq. 14 or 16.

Discontinuity surfaces of the ``rendezvous`` location: the gate
``cos(eps_rdv) - cos(kappa pi/2)`` (positive where ``|eps_rdv| <= kappa
pi/2``) and, with eq. 14, ``sin(eps_rdv)`` for ``sign(eps_rdv)``. The gate
enters affinely, ``v_i = v_on (1 + sigma_gate)/2``, so that a Filippov
sliding motion along it, if any, is the convex combination of the two sides
(and a sample within the tolerance of the gate gets half of ``v_on``).

References
----------
Guerra et al. 2015, eq. (13)-(16).
"""

import numpy as np

from .following import denominator

__all__ = ["rendezvous_control"]


def rendezvous_control(eps_rdv, sigma_eps, sigma_gate, z1, C_alpha, S_alpha, v_hat, *, rho_rdv,
                       K_rdv, eta_bar, d_min, d_max, omega_max, variant, omega_variant,
                       eta_v_variant):
    """U2 for many followers.

    Parameters
    ----------
    eps_rdv : ndarray, shape (n,)
        ``theta_i - alpha_i`` wrapped to ``[-pi, pi)`` [rad].
    sigma_eps : ndarray, shape (n,)
        Side of ``sin(eps_rdv)`` (replaces ``sign(eps_rdv)`` of eq. 14;
        unused with eq. 16).
    sigma_gate : ndarray, shape (n,)
        Side of the gate ``cos(eps_rdv) - cos(kappa pi/2)``.
    z1 : ndarray, shape (n,)
        Distance to the leader [m], ``> 0``.
    C_alpha, S_alpha : ndarray, shape (n,)
    v_hat : ndarray, shape (n,)
        ``v_L_hat`` [m/s].
    rho_rdv, K_rdv, eta_bar, d_min, d_max : float
    omega_max : float
        Saturation of ``omega_i`` in the ``eq16`` reading [rad/s].
    variant : {'literal', 'corrected'}
        The ``denominator`` variant.
    omega_variant : {'eq14', 'eq16'}
    eta_v_variant : {'zero', 'bound'}

    Returns
    -------
    v, omega : ndarray, shape (n,)
        [m/s], [rad/s].

    References
    ----------
    Guerra et al. 2015, eq. (13), (14), (16).
    """
    den = denominator(d_min, variant)
    lead = C_alpha * v_hat
    if eta_v_variant == "bound":
        lead = lead + np.abs(C_alpha) * eta_bar
    v = (0.5 * (1.0 + sigma_gate)) * (np.cos(eps_rdv) * (lead + rho_rdv) / den)
    comp = -(S_alpha * v_hat + np.abs(S_alpha) * eta_bar + np.sin(eps_rdv) * (1.0 + d_max) * v) / z1
    if omega_variant == "eq14":
        omega = comp - rho_rdv * sigma_eps - (K_rdv + (d_max - d_min) * np.abs(v) / z1) * eps_rdv
        return v, omega
    # eq. 16: gain z1/([d_max - d_min]|v|) is infinite where v = 0; the
    # saturation at omega_max then gives -omega_max sign(eps_rdv).
    gden = (d_max - d_min) * np.abs(v)
    with np.errstate(divide="ignore", invalid="ignore"):
        gain_term = np.where(gden > 0.0, z1 * eps_rdv / np.where(gden > 0.0, gden, 1.0),
                             np.copysign(np.inf, eps_rdv) * (eps_rdv != 0.0))
    gain_term = np.nan_to_num(gain_term, nan=0.0)
    omega = np.clip(comp - K_rdv * eps_rdv - gain_term, -omega_max, omega_max)
    return v, omega
