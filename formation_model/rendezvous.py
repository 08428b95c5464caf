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

References
----------
Guerra et al. 2015, eq. (1), (13)-(16), Lemma 2; ``proofs.lemmas`` (check
``lemma2_V_rdv``) for the corrected law.
"""

import numpy as np

from .following import denominator

__all__ = ["rendezvous_control", "rendezvous_omega_corrected"]


def rendezvous_control(eps_rdv, sigma_eps, sigma_gate, z1, C_alpha, S_alpha, v_hat, *, rho_rdv,
                       K_rdv, eta_bar, d_min, d_max, omega_max, variant, omega_variant,
                       eta_v_variant, state_terms=None):
    """U2 for many followers.

    Parameters
    ----------
    eps_rdv : ndarray, shape (n,)
        ``theta_i - alpha_i`` wrapped to ``[-pi, pi)`` [rad].
    sigma_eps : ndarray, shape (n,)
        Side of ``sin(eps_rdv)`` (replaces ``sign(eps_rdv)`` of eq. 14 and
        of its correction; unused with eq. 16).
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
    variant : {'literal', 'corrected'} or ndarray of str, shape (B, 1)
        The ``denominator`` variant. With a leading batch axis on the
        arrays (``B`` runs), every variant and scalar parameter may be given
        per run, shape ``(B, 1)``; the reading is then selected per run.
    omega_variant : {'eq14', 'eq16', 'corrected'} or ndarray of str
        The ``rendezvous_omega`` variant. ``corrected`` divides by ``1 +
        d_min`` whatever the ``denominator`` variant (which still sets
        ``den`` in ``v_i``), as :func:`rendezvous_omega_corrected` explains.
    eta_v_variant : {'zero', 'bound'} or ndarray of str
    state_terms : dict, optional
        Scratch space shared by calls at one state, as in
        :func:`formation_model.following.following_control`: the parts that
        do not depend on the sides are computed on the first call and reused.

    Returns
    -------
    v, omega : ndarray, shape (n,)
        [m/s], [rad/s].

    References
    ----------
    Guerra et al. 2015, eq. (13), (14), (16).
    """
    terms = None if state_terms is None else state_terms.get("U2")
    if terms is None:
        den = denominator(d_min, variant)
        lead = C_alpha * v_hat
        if not isinstance(eta_v_variant, str):
            lead = np.where(eta_v_variant == "bound", lead + np.abs(C_alpha) * eta_bar, lead)
        elif eta_v_variant == "bound":
            lead = lead + np.abs(C_alpha) * eta_bar
        # v_i of eq. 13 with the gate open; the leader's part of the
        # compensation of eq. 14/16; the factor of v_i in it
        terms = (np.cos(eps_rdv) * (lead + rho_rdv) / den, S_alpha * v_hat + np.abs(S_alpha) * eta_bar,
                 np.sin(eps_rdv) * (1.0 + d_max))
        if state_terms is not None:
            state_terms["U2"] = terms
    v_open, head, sin_gain = terms
    v = (0.5 * (1.0 + sigma_gate)) * v_open
    comp = -(head + sin_gain * v) / z1

    def omega_of(name):
        if name == "eq14":
            return comp - rho_rdv * sigma_eps - (K_rdv + (d_max - d_min) * np.abs(v) / z1) * eps_rdv
        if name == "corrected":
            return rendezvous_omega_corrected(eps_rdv, sigma_eps, z1, S_alpha, v_hat, v, rho_rdv=rho_rdv,
                                              K_rdv=K_rdv, eta_bar=eta_bar, d_min=d_min, d_max=d_max)
        # eq. 16: gain z1/([d_max - d_min]|v|) is infinite where v = 0, so the
        # term is +-inf there (0/0 = nan, i.e. eps_rdv = 0, counts as 0); the
        # saturation at omega_max then gives -omega_max sign(eps_rdv).
        with np.errstate(divide="ignore", invalid="ignore"):
            gain_term = np.nan_to_num(z1 * eps_rdv / ((d_max - d_min) * np.abs(v)), nan=0.0)
        return np.clip(comp - K_rdv * eps_rdv - gain_term, -omega_max, omega_max)

    if isinstance(omega_variant, str):
        return v, omega_of(omega_variant)
    omega = None
    for name in np.unique(omega_variant).tolist():
        w = omega_of(name)
        omega = w if omega is None else np.where(omega_variant == name, w, omega)
    return v, omega


def rendezvous_omega_corrected(eps_rdv, sigma_eps, z1, S_alpha, v_hat, v, *, rho_rdv, K_rdv, eta_bar,
                               d_min, d_max):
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
    eps_rdv : ndarray, shape (n,)
        ``theta_i - alpha_i`` wrapped to ``[-pi, pi)`` [rad].
    sigma_eps : ndarray, shape (n,)
        Side of ``sin(eps_rdv)``; stands for ``sign(eps_rdv)``.
    z1 : ndarray, shape (n,)
        Distance to the leader [m], ``> 0``.
    S_alpha : ndarray, shape (n,)
        ``sin(alpha_i - theta_L)``.
    v_hat : ndarray, shape (n,)
        ``v_L_hat`` [m/s].
    v : ndarray, shape (n,)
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
    ndarray, shape (n,)
        ``omega_i`` [rad/s].

    References
    ----------
    Guerra et al. 2015, eq. (1), (14), Lemma 2; ``proofs.lemmas._omega_rdv``.
    """
    abs_S = np.abs(S_alpha)
    robust = (abs_S * eta_bar + abs_S * v_hat * (d_max - d_min) / (1.0 + d_min)) / z1 + rho_rdv
    return -(S_alpha * v_hat / z1 + sigma_eps * robust + (1.0 + d_max) * v * np.sin(eps_rdv) / z1
             + K_rdv * eps_rdv) / (1.0 + d_min)
