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
    omega_i = -(S_alpha v_L_hat/z_1i + sign(eps_rdv) R + [1 + d_max] v_i sin(eps_rdv)/z_1i
                + K_rdv eps_rdv) / (1 + d_min),
    R = |S_alpha| (eta_bar + v_L_hat [d_max - d_min]/(1 + d_min))/z_1i + rho_rdv
                                                              (eq. 14 corrected)

Variants (:mod:`formation_model.variants`): ``denominator`` for ``den``,
``eta_v`` for the unknown ``eta_v``, ``rendezvous_omega`` for eq. 14, eq. 16
or eq. 14 corrected.

Discontinuity surfaces of the ``rendezvous`` location: the gate
``cos(eps_rdv) - cos(kappa pi/2)`` (positive where ``|eps_rdv| <= kappa
pi/2``) and, with eq. 14 and its correction, ``sin(eps_rdv)`` for
``sign(eps_rdv)``. The gate
enters affinely, ``v_i = v_on (1 + sigma_gate)/2``, so that a Filippov
sliding motion along it, if any, is the convex combination of the two sides
(and a sample within the tolerance of the gate gets half of ``v_on``).

Each formula is written once, for one follower in floats (:func:`u2`,
:func:`omega_corrected`, :func:`surfaces`; compiled with numba,
:mod:`formation_model.scalar`); the model calls them through the loops of
:mod:`formation_model.kernels`; :func:`rendezvous_control` and
:func:`rendezvous_omega_corrected` are generated from them for arrays.

References
----------
Guerra et al. 2015, eq. (1), (13)-(16), Lemma 2; ``proofs.lemmas`` (check
``lemma2_V_rdv``) for the corrected law.
"""

import math

import numpy as np

from . import constants
from .scalar import FLOAT_MAX, compiled, divide, maximum, minimum

__all__ = ["u2", "omega_corrected", "surfaces", "rendezvous_control", "rendezvous_omega_corrected",
           "EQ14", "EQ16", "CORRECTED"]

#: The ``rendezvous_omega`` readings as the compiled law reads them: their
#: index in :data:`formation_model.constants.VARIANTS`.
EQ14, EQ16, CORRECTED = (constants.VARIANTS["rendezvous_omega"].index(name)
                         for name in ("eq14", "eq16", "corrected"))


@compiled
def omega_corrected(eps_rdv, sigma_eps, z1, S_alpha, v_hat, v, rho_rdv, K_rdv, eta_bar, d_min, d_max):
    """``omega_i`` of eq. 14 corrected so that Lemma 2 (item 1) holds.

    ::

        omega_i = -(S_alpha v_L_hat/z_1i + sign(eps_rdv) R
                    + [1 + d_max] v_i sin(eps_rdv)/z_1i + K_rdv eps_rdv) / (1 + d_min)
        R = (|S_alpha| eta_bar + |S_alpha| v_L_hat [d_max - d_min]/(1 + d_min))/z_1i + rho_rdv

    This is the law of ``proofs.lemmas`` (variant ``rendezvous_omega =
    corrected``), symbol for symbol. Why each change to eq. 14: by eq. 1,
    ``eps_rdv' = (1 + d_2i) omega_i + ((v_L_hat + eta_v) S_alpha + (1 +
    d_1i) v_i sin(eps_rdv))/z_1i``, and the paper's ``dV_rdv/dt`` drops the
    factor ``1 + d_2i``.

    - Dividing by ``1 + d_min``, the smallest value of ``1 + d_2i``, makes
      ``(1 + d_2i)/(1 + d_min) >= 1``, so every damping term keeps at least
      its nominal strength: ``K_rdv eps^2`` and ``rho_rdv |eps|``.
    - ``sign(eps_rdv)`` goes on ``|S_alpha| eta_bar``. Without it that term
      pushes ``eps_rdv`` the wrong way when ``eps_rdv < 0`` (Lemma 2 then
      fails even without disturbance).
    - The compensation ``S_alpha v_L_hat/z_1i`` is multiplied by the
      unknown ``(1 + d_2i)/(1 + d_min)``. The mismatch, at most ``|S_alpha|
      v_L_hat [d_max - d_min]/((1 + d_min) z_1i)``, is dominated by a robust
      term of that size. It replaces the gain ``[d_max - d_min]|v_i|/z_1i``
      of eq. 14, which multiplies ``eps_rdv`` and so does not dominate it.

    With these changes ``eps_rdv eps_rdv' <= -K_rdv eps_rdv^2 - rho_rdv
    |eps_rdv|`` (i.e. ``V_rdv' <= -2 K_rdv V_rdv - rho_rdv sqrt(2 V_rdv)``)
    for every ``d_1i, d_2i`` in ``[d_min, d_max]`` and ``|eta_v| <=
    eta_bar``, provided ``v_i >= 0``. ``proofs`` checks the bound on that
    domain. Eq. 13 gives ``v_i < 0`` when ``C_alpha v_L_hat`` is below
    ``-rho_rdv`` (the leader driving towards the follower faster than
    ``rho_rdv``). There the term ``[(1 + d_1i) - (1 + d_2i)(1 + d_max)/(1 +
    d_min)] v_i eps sin(eps)/z_1i`` can be positive, and the bound is not
    guaranteed.

    Parameters
    ----------
    eps_rdv : float
        ``theta_i - alpha_i`` wrapped to ``[-pi, pi)`` [rad].
    sigma_eps : float
        Side of ``sin(eps_rdv)``; stands for ``sign(eps_rdv)``.
    z1 : float
        Distance to the leader [m], ``> 0``.
    S_alpha : float
        ``sin(alpha_i - theta_L)``.
    v_hat : float
        ``v_L_hat`` [m/s].
    v : float
        ``v_i`` of eq. 13 [m/s].
    rho_rdv : float
        [rad/s].
    K_rdv : float
        [1/s].
    eta_bar : float
        Bound of the differentiator error [m/s].
    d_min, d_max : float
        Disturbance bounds, ``-1 < d_min <= d_max``.

    Returns
    -------
    float
        ``omega_i`` [rad/s].

    References
    ----------
    Guerra et al. 2015, eq. (1), (14), Lemma 2; ``proofs.lemmas`` (the law ``omega_rdv``).
    """
    abs_S = abs(S_alpha)
    robust = divide(abs_S * eta_bar + abs_S * v_hat * (d_max - d_min) / (1.0 + d_min), z1) + rho_rdv
    return -(divide(S_alpha * v_hat, z1) + sigma_eps * robust + divide((1.0 + d_max) * v * math.sin(eps_rdv), z1)
             + K_rdv * eps_rdv) / (1.0 + d_min)


@compiled
def u2(eps_rdv, sigma_gate, sigma_eps, z1, C_alpha, S_alpha, v_hat, rho_rdv, K_rdv, eta_bar, d_min, d_max,
       omega_max, literal, reading, eta_bound):
    """U2 of eq. 13 with ``omega_i`` of eq. 14, eq. 16 or the correction, for one follower.

    Parameters
    ----------
    eps_rdv : float
        ``theta_i - alpha_i`` wrapped to ``[-pi, pi)`` [rad].
    sigma_gate : float
        Side of the gate ``cos(eps_rdv) - cos(kappa pi/2)``.
    sigma_eps : float
        Side of ``sin(eps_rdv)`` (replaces ``sign(eps_rdv)`` of eq. 14 and
        of its correction; unused with eq. 16).
    z1 : float
        Distance to the leader [m], ``> 0``.
    C_alpha, S_alpha : float
    v_hat : float
        ``v_L_hat`` [m/s].
    rho_rdv, K_rdv, eta_bar, d_min, d_max : float
    omega_max : float
        Saturation of ``omega_i`` in the ``eq16`` reading [rad/s].
    literal : bool
        The ``denominator`` variant is ``literal`` (it sets ``den`` of
        ``v_i``; the corrected ``omega_i`` divides by ``1 + d_min`` whatever
        it is, as :func:`omega_corrected` explains).
    reading : int
        The ``rendezvous_omega`` variant: :data:`EQ14`, :data:`EQ16` or
        :data:`CORRECTED`.
    eta_bound : bool
        The ``eta_v`` variant is ``bound`` (``C_alpha (v_L_hat + eta_v)``
        replaced by ``C_alpha v_L_hat + |C_alpha| eta_bar``), else ``zero``.

    Returns
    -------
    v, omega : float
        [m/s], [rad/s].

    References
    ----------
    Guerra et al. 2015, eq. (13), (14), (16).
    """
    den = constants.denominator(d_min, literal)
    lead = C_alpha * v_hat
    if eta_bound:
        lead = lead + abs(C_alpha) * eta_bar
    # v_i of eq. 13 with the gate open; the leader's part of the compensation
    # of eq. 14/16; the factor of v_i in it
    v_open = math.cos(eps_rdv) * (lead + rho_rdv) / den
    head = S_alpha * v_hat + abs(S_alpha) * eta_bar
    sin_gain = math.sin(eps_rdv) * (1.0 + d_max)
    v = (0.5 * (1.0 + sigma_gate)) * v_open
    comp = divide(-(head + sin_gain * v), z1)
    spread = d_max - d_min
    if reading == EQ14:
        return v, comp - rho_rdv * sigma_eps - (K_rdv + divide(spread * abs(v), z1)) * eps_rdv
    if reading == CORRECTED:
        return v, omega_corrected(eps_rdv, sigma_eps, z1, S_alpha, v_hat, v, rho_rdv, K_rdv, eta_bar, d_min, d_max)
    # eq. 16: the gain z1/([d_max - d_min]|v|) is infinite where v = 0, so the
    # term is +-inf there (0/0 = nan, i.e. eps_rdv = 0, counts as 0, as
    # np.nan_to_num); the saturation at omega_max then gives -omega_max sign(eps_rdv).
    q = divide(z1 * eps_rdv, spread * abs(v))
    if q != q:
        q = 0.0
    elif q == math.inf:
        q = FLOAT_MAX
    elif q == -math.inf:
        q = -FLOAT_MAX
    return v, minimum(maximum(comp - K_rdv * eps_rdv - q, -omega_max), omega_max)


@compiled
def surfaces(theta, alpha, cos_kappa):
    """The surfaces of ``rendezvous`` for one follower: the gate
    ``cos(eps_rdv) - cos(kappa pi/2)`` of eq. 13 and ``sin(eps_rdv)`` of
    eq. 14, from the unwrapped angles [rad]."""
    return math.cos(theta - alpha) - cos_kappa, math.sin(theta - alpha)


_u2 = np.vectorize(u2, otypes=[float, float])
_omega_corrected = np.vectorize(omega_corrected, otypes=[float])


def rendezvous_control(eps_rdv, sigma_eps, sigma_gate, z1, C_alpha, S_alpha, v_hat, *, rho_rdv,
                       K_rdv, eta_bar, d_min, d_max, omega_max, variant, omega_variant, eta_v_variant):
    """:func:`u2` over arrays of followers (broadcast), with the variants by name.

    ``variant``, ``omega_variant``, ``eta_v_variant`` are the
    ``denominator``, ``rendezvous_omega`` and ``eta_v`` readings (one, or an
    array of one per run); the other parameters those of :func:`u2`.

    Returns
    -------
    v, omega : ndarray
        [m/s], [rad/s].
    """
    readings = constants.VARIANTS["rendezvous_omega"]
    reading = np.vectorize(readings.index, otypes=[np.int64])(omega_variant)
    return _u2(eps_rdv, sigma_gate, sigma_eps, z1, C_alpha, S_alpha, v_hat, rho_rdv, K_rdv, eta_bar, d_min,
               d_max, omega_max, np.asarray(variant) == "literal", reading, np.asarray(eta_v_variant) == "bound")


def rendezvous_omega_corrected(eps_rdv, sigma_eps, z1, S_alpha, v_hat, v, *, rho_rdv, K_rdv, eta_bar,
                               d_min, d_max):
    """:func:`omega_corrected` over arrays (broadcast) [rad/s]."""
    return _omega_corrected(eps_rdv, sigma_eps, z1, S_alpha, v_hat, v, rho_rdv, K_rdv, eta_bar, d_min, d_max)
