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
    # maximum/minimum rather than np.clip, whose wrapper costs twice as much on
    # the few-element arrays of a small formation (same values).
    return np.minimum(np.maximum((z1 - delta) / (delta_tilde - delta), 0.0), 1.0)


def denominator(d_min, variant):
    """Denominator of eq. 10, 12, 13, 16 and 19.

    Parameters
    ----------
    d_min : float
        Lower disturbance bound, ``-1 < d_min``.
    variant : {'literal', 'corrected'} or ndarray of str
        ``1 - d_min`` as printed, or ``1 + d_min`` (the worst-case gain of
        ``1 + d_{k,i}``); see :mod:`formation_model.variants`. An array
        (shape ``(B, 1)``, one reading per run of a batch) selects per run.

    Returns
    -------
    float or ndarray
    """
    if isinstance(variant, str):
        return 1.0 - d_min if variant == "literal" else 1.0 + d_min
    return np.where(variant == "literal", 1.0 - d_min, 1.0 + d_min)


def rho_0(omega_hat, d_min, d_max, eta_bar, variant):
    """``rho_0`` of eq. 10.

    Parameters
    ----------
    omega_hat : ndarray
        ``omega_L_hat`` [rad/s].
    d_min, d_max, eta_bar : float
    variant : {'literal', 'corrected'} or ndarray of str
        ``literal``: ``|omega_hat|^((d_max - d_min)/(1 - d_min)) + eta_bar``
        (a power, as typeset); ``corrected``: ``|omega_hat| (d_max -
        d_min)/(1 + d_min) + eta_bar`` (the product the proof needs). An
        array (shape ``(B, 1)``) selects per run of a batch.

    Returns
    -------
    ndarray
        [rad/s]
    """
    if not isinstance(variant, str):
        return np.where(variant == "literal", rho_0(omega_hat, d_min, d_max, eta_bar, "literal"),
                        rho_0(omega_hat, d_min, d_max, eta_bar, "corrected"))
    if variant == "literal":
        return np.abs(omega_hat) ** ((d_max - d_min) / (1.0 - d_min)) + eta_bar
    return np.abs(omega_hat) * ((d_max - d_min) / (1.0 + d_min)) + eta_bar


def following_control(eps_f, sigma_eps, sigma_C, z1, v_hat, omega_hat, *, K_f, rho_f, eta_bar,
                      d_min, d_max, delta, delta_tilde, variant, state_terms=None):
    """U1 of eq. 12 for many followers.

    Parameters
    ----------
    eps_f : ndarray, shape (n,) or (B, n)
        ``theta_L - theta_i`` wrapped to ``[-pi, pi)`` [rad]; a leading
        batch axis (``B`` runs) is allowed throughout, with per-run
        parameters of shape ``(B, 1)`` and ``delta``, ``delta_tilde`` of
        shape ``(B, n)``.
    sigma_eps, sigma_C : ndarray, shape (n,)
        Sides of the surfaces ``sin(eps_f)`` and ``C_alpha`` (they replace
        ``sign(eps_f)`` and ``sign(C_alpha)``).
    z1 : ndarray, shape (n,)
        Distance to the leader [m].
    v_hat, omega_hat : ndarray, shape (n,)
        Differentiator estimates of ``v_L`` [m/s] and ``omega_L`` [rad/s].
    K_f, rho_f, eta_bar, d_min, d_max : float or ndarray, shape (B, 1)
    delta, delta_tilde : ndarray, shape (n,)
        ``zeta`` thresholds [m].
    variant : {'literal', 'corrected'} or ndarray of str, shape (B, 1)
        The ``denominator`` variant.
    state_terms : dict, optional
        Scratch space shared by calls at one state. The parts of the law
        that do not depend on the sides are stored there on the first call
        and reused afterwards: the engine evaluates the control at one state
        with several side vectors when it forms Filippov combinations.
        ``None`` computes everything afresh.

    Returns
    -------
    v, omega : ndarray, shape (n,)
        [m/s], [rad/s].

    References
    ----------
    Guerra et al. 2015, eq. (10) and (12).
    """
    terms = None if state_terms is None else state_terms.get("U1")
    if terms is None:
        den = denominator(d_min, variant)
        # K_f |eps_f| + rho_f + rho_0 of eq. 10; zeta and the speed term of eq. 12
        gain = K_f * np.abs(eps_f) + rho_f + rho_0(omega_hat, d_min, d_max, eta_bar, variant)
        terms = (den, gain, zeta(z1, delta, delta_tilde), (eta_bar + d_max * v_hat) / den)
        if state_terms is not None:
            state_terms["U1"] = terms
    den, gain, ramp, speed = terms
    omega = (omega_hat + gain * sigma_eps) / den
    v_on = ramp * sigma_C * speed + v_hat
    v = np.where(np.abs(sigma_eps) < 1.0, v_on, 0.0)
    return v, omega
