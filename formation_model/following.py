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

Each formula is written once, for one follower in floats (:func:`u1`,
:func:`zeta`, :func:`surfaces`; compiled with numba,
:mod:`formation_model.scalar`); the model calls them through the loops of
:mod:`formation_model.kernels`. :func:`following_control` and the array
forms of :func:`zeta`, :func:`denominator` and :func:`rho_0` are generated
from them (``np.vectorize``) for callers holding arrays.

References
----------
Guerra et al. 2015, eq. (9)-(12) and the definition of ``zeta``.
"""

import math

import numpy as np

from . import constants
from .scalar import compiled, maximum, minimum

__all__ = ["u1", "zeta", "surfaces", "zeta_of", "denominator", "rho_0", "following_control"]


@compiled
def zeta(z1, delta, delta_tilde):
    """Ramp ``zeta(z_1)`` of section 3.2, of one follower.

    Parameters
    ----------
    z1 : float
        Distance to the leader [m].
    delta, delta_tilde : float
        ``delta < delta_tilde`` [m].

    Returns
    -------
    float
        0 below ``delta``, 1 above ``delta_tilde``, linear in between.
    """
    return minimum(maximum((z1 - delta) / (delta_tilde - delta), 0.0), 1.0)


@compiled
def u1(eps_f, sigma_eps, sigma_C, z1, v_hat, omega_hat, K_f, rho_f, eta_bar, d_min, d_max, delta, delta_tilde,
       literal):
    """U1 of eq. 10 and 12 for one follower.

    Parameters
    ----------
    eps_f : float
        ``theta_L - theta_i`` wrapped to ``[-pi, pi)`` [rad].
    sigma_eps, sigma_C : float
        Sides of the surfaces ``sin(eps_f)`` and ``C_alpha`` (they replace
        ``sign(eps_f)`` and ``sign(C_alpha)``).
    z1 : float
        Distance to the leader [m].
    v_hat, omega_hat : float
        Differentiator estimates of ``v_L`` [m/s] and ``omega_L`` [rad/s].
    K_f, rho_f, eta_bar, d_min, d_max : float
    delta, delta_tilde : float
        ``zeta`` thresholds [m].
    literal : bool
        The ``denominator`` variant is ``literal``.

    Returns
    -------
    v, omega : float
        [m/s], [rad/s].

    References
    ----------
    Guerra et al. 2015, eq. (10) and (12).
    """
    den = constants.denominator(d_min, literal)
    # K_f |eps_f| + rho_f + rho_0 of eq. 10; zeta and the speed term of eq. 12
    gain = K_f * abs(eps_f) + rho_f + constants.rho_0(omega_hat, d_min, d_max, eta_bar, literal)
    ramp = zeta(z1, delta, delta_tilde)
    speed = (eta_bar + d_max * v_hat) / den
    omega = (omega_hat + gain * sigma_eps) / den
    v = ramp * sigma_C * speed + v_hat if abs(sigma_eps) < 1.0 else 0.0
    return v, omega


@compiled
def surfaces(theta_L, theta, alpha):
    """The surfaces of ``following`` for one follower: ``sin(eps_f)`` (eq. 10)
    and ``C_alpha = cos(alpha_i - theta_L)`` (eq. 12), from the unwrapped
    angles [rad] (sin and cos do not depend on the wrapping)."""
    return math.sin(theta_L - theta), math.cos(alpha - theta_L)


def _literal(variant):
    # a reading of the denominator variant (a string or an array of strings) as the laws' flag
    return np.asarray(variant) == "literal"


_zeta = np.vectorize(zeta, otypes=[float])
_denominator = np.vectorize(constants.denominator, otypes=[float])
_rho_0 = np.vectorize(constants.rho_0, otypes=[float])
_u1 = np.vectorize(u1, otypes=[float, float])


def zeta_of(z1, delta, delta_tilde):
    """:func:`zeta` over arrays (broadcast)."""
    return _zeta(z1, delta, delta_tilde)


def denominator(d_min, variant):
    """:func:`formation_model.constants.denominator` over arrays, with the variant by name.

    Parameters
    ----------
    d_min : float or ndarray
    variant : {'literal', 'corrected'} or ndarray of str
        One reading, or one per run of a batch (broadcast).
    """
    return _denominator(d_min, _literal(variant))


def rho_0(omega_hat, d_min, d_max, eta_bar, variant):
    """:func:`formation_model.constants.rho_0` over arrays, with the variant by name [rad/s]."""
    return _rho_0(omega_hat, d_min, d_max, eta_bar, _literal(variant))


def following_control(eps_f, sigma_eps, sigma_C, z1, v_hat, omega_hat, *, K_f, rho_f, eta_bar,
                      d_min, d_max, delta, delta_tilde, variant):
    """:func:`u1` over arrays of followers (broadcast; a leading batch axis allowed).

    Parameters are those of :func:`u1`, as arrays or floats, with
    ``variant`` the ``denominator`` reading by name (one, or an array of
    one per run).

    Returns
    -------
    v, omega : ndarray
        [m/s], [rad/s].
    """
    return _u1(eps_f, sigma_eps, sigma_C, z1, v_hat, omega_hat, K_f, rho_f, eta_bar, d_min, d_max, delta,
               delta_tilde, _literal(variant))
