"""The small definitions model and proofs share: variants, ``T_f_bar``, ``Delta_i``, the denominator, ``rho_0``.

Numeric, in floats (each compiled with the laws that call it,
:mod:`formation_model.scalar`). ``proofs`` holds their symbolic twins
(``proofs.bounds.T_f_bar``, ``bounds.Delta``, ``bounds.rho_0``,
``symbols.denominator``, ``params.VARIANTS``) and tests/proofs/test_twins.py
holds the two equal at seeded random points (docs/design.md §8).

References
----------
Guerra et al. 2015, eq. (10)-(12) and the definition of ``Delta_i`` after
eq. 12; docs/design.md §9 (the variants).
"""

import math

from .scalar import compiled

__all__ = ["VARIANTS", "T_f_bar", "Delta", "denominator", "rho_0"]

#: Allowed readings per variant key (a schema, not parameters); the readings
#: are explained in :mod:`formation_model.variants`. The compiled laws read a
#: reading as its index in its tuple (:data:`formation_model.kernels.LAW_CODES`).
VARIANTS = {
    "denominator": ("literal", "corrected"),
    "rendezvous_omega": ("eq14", "eq16", "corrected"),
    "eta_v": ("zero", "bound"),
    "avoidance_exit": ("literal", "corrected"),
}


def T_f_bar(K_f, rho_f):
    """Upper bound of the U1 orientation time, after eq. 11 [s].

    ``T_f_bar = ln(1 + K_f pi / rho_f) / K_f``.
    """
    return math.log1p(K_f * math.pi / rho_f) / K_f


def Delta(delta, v_L_max, K_f, rho_f):
    """Following-zone radius ``Delta_i = delta_i + v_L_max T_f_bar`` (after eq. 12) [m]."""
    return delta + v_L_max * T_f_bar(K_f, rho_f)


@compiled
def denominator(d_min, literal):
    """Denominator of eq. 10, 12, 13, 16 and 19: ``1 - d_min`` as printed
    (``literal``) or ``1 + d_min``, the worst-case gain of ``1 + d_{k,i}``."""
    return 1.0 - d_min if literal else 1.0 + d_min


@compiled
def rho_0(omega_hat, d_min, d_max, eta_bar, literal):
    """``rho_0`` of eq. 10 [rad/s].

    ``literal``: ``|omega_hat|^((d_max - d_min)/(1 - d_min)) + eta_bar`` (a
    power, as typeset); else ``|omega_hat| (d_max - d_min)/(1 + d_min) +
    eta_bar`` (the product the proof needs).
    """
    if literal:
        return abs(omega_hat) ** ((d_max - d_min) / (1.0 - d_min)) + eta_bar
    return abs(omega_hat) * ((d_max - d_min) / (1.0 + d_min)) + eta_bar
