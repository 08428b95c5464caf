"""Readings of the places where the paper is ambiguous or inconsistent.

Each key names one place; its values are the readings offered. The chosen
variants are part of every scenario and recorded in every trace, so that no
reading is picked silently (docs/design.md §9).

``denominator`` (eq. 10, 12, 13, 16, 19)
    ``literal``: divide by ``1 - d_min`` and take
    ``rho_0 = |omega_L_hat|^((d_max - d_min)/(1 - d_min)) + eta_bar`` (a
    power), as printed. ``corrected``: divide by ``1 + d_min`` and take
    ``rho_0 = |omega_L_hat| (d_max - d_min)/(1 + d_min) + eta_bar`` (a
    product). Why: ``d_min`` is a signed lower bound (``-1 < d_min``), so the
    worst case of ``(1 + d_{2,i}) omega_i`` is ``(1 + d_min) omega_i``; the
    robustness argument of eq. 9-11 goes through only when the control is
    divided by ``1 + d_min`` and the mismatch ``omega_L_hat (d_2 - d_min)/(1 +
    d_min)`` is dominated, which is a product, not a power.
``rendezvous_omega`` (section 3.3)
    ``eq14``: ``omega_i`` of eq. 14, with ``-rho_rdv sign(eps_rdv)`` and the
    gain ``[d_max - d_min]|v_i|/z_1i``, the law from which
    ``V_rdv' <= -2 K_rdv V_rdv - rho_rdv sqrt(2 V_rdv)`` is derived.
    ``eq16``: ``omega_i`` of the summary eq. 16, without the sign term and
    with the inverted gain ``z_1i/([d_max - d_min]|v_i|)``; that gain is
    unbounded when ``v_i = 0`` (outside ``|eps_rdv| <= kappa pi/2``), so this
    reading saturates ``omega_i`` at ``+-omega_max``, the followers' angular
    speed bound of section 2.
    ``corrected``: eq. 14 rewritten so that the claim of Lemma 2 (item 1),
    ``V_rdv' <= -2 K_rdv V_rdv - rho_rdv sqrt(2 V_rdv)``, holds for every
    disturbance in ``[d_min, d_max]`` and every ``|eta_v| <= eta_bar``. The
    law is divided by ``1 + d_min``; ``sign(eps_rdv)`` multiplies
    ``|S_alpha| eta_bar`` and ``rho_rdv``; and the gain ``[d_max -
    d_min]|v_i|/z_1i`` becomes the robust term ``|S_alpha| v_L_hat [d_max -
    d_min]/((1 + d_min) z_1i)``. It is the law that ``proofs`` checks under
    the same name. Why: neither printed law satisfies the lemma (eq. 14
    fails even without disturbance, eq. 16 near ``eps_rdv = 0``). The
    derivation is in
    :func:`formation_model.rendezvous.rendezvous_omega_corrected`. The
    ``denominator`` variant still sets the denominator of ``v_i`` (eq. 13).
``eta_v`` (eq. 13)
    The law uses the unknown estimation error ``eta_v = v_L - v_L_hat``.
    ``zero``: replace it by 0 (use the estimate as if exact).
    ``bound``: replace ``C_alpha (v_L_hat + eta_v)`` by its worst case
    ``C_alpha v_L_hat + |C_alpha| eta_bar`` over ``|eta_v| <= eta_bar``, the
    same treatment eq. 14 gives ``S_alpha`` (``S_alpha v_L_hat +
    |S_alpha| eta_bar``).
``avoidance_exit`` (eq. 8 versus section 3)
    ``literal``: leave U3 as soon as the robot is outside ``X_lambda_i``, as
    eq. 8 is printed (no hysteresis gap). ``corrected``: leave U3 outside
    ``X_Lambda_i``, as the text of section 3 ("kept active until ``q_i notin
    X_Lambda_i``") and of section 3.4 ("until all the robots exit a bigger
    circle of radius ``Lambda_i``") say. The radius of exit is also the
    radius within which robots take part in the meeting point of section
    3.4, since those are the robots that keep U3 active.

References
----------
Guerra et al. 2015, eq. (8), (10), (12)-(14), (16), (19), Lemma 2; docs/design.md
§9.
"""

from .constants import VARIANTS

__all__ = ["VARIANTS", "check_variants"]


def check_variants(variants):
    """Return the first problem with a variants dict, or None.

    Parameters
    ----------
    variants : dict
        Must have exactly the keys of :data:`VARIANTS`.

    Returns
    -------
    tuple of (field, value, rule) or None
    """
    for key, value in variants.items():
        if key not in VARIANTS:
            return (f"variants.{key}", value, f"unknown variant; known: {', '.join(VARIANTS)}")
        if value not in VARIANTS[key]:
            return (f"variants.{key}", value, f"must be one of {', '.join(VARIANTS[key])}")
    for key in VARIANTS:
        if key not in variants:
            return (f"variants.{key}", None, "required")
    return None
