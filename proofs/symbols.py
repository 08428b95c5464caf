"""Sympy symbols for the paper's parameters and variables.

Parameter symbols carry the ASCII names of the scenario parameter dict
(docs/interfaces.md); per-follower parameters get a ``_i`` suffix because
one symbol stands for the value of follower ``i``.  Symbols are declared
``real`` only: no positivity is assumed, so that a relation such as
``K_f > 0`` stays a relation to evaluate instead of collapsing to ``True``.

References
----------
Guerra, Efimov, Zheng, Perruquetti, "Robust Decentralized Supervisory Control
in a Leader-Follower Configuration with Obstacle Avoidance", IFAC MICNON 2015,
sections 2 and 3.
"""
import sympy as sp

__all__ = [
    "SCALAR", "FOLLOWER", "d_min", "d_max", "v_L_max", "omega_L_max", "v_max",
    "omega_max", "K_f", "rho_f", "rho_1", "rho_rdv", "K_rdv", "kappa", "rho_2",
    "k", "eta_bar", "delta_min", "delta_max", "delta_i", "Delta_i", "lambda_i",
    "Lambda_i", "delta_tilde_i", "t", "t0", "t1", "eps0", "gamma0", "z1_t0",
    "z1_t1", "z2_0", "omega_L_hat", "d_ci", "M", "denominator",
]

_r = dict(real=True)

# Scalar parameters (section 2, eq. 10-19); names equal the parameter keys.
d_min, d_max = sp.symbols("d_min d_max", **_r)
v_L_max, omega_L_max, v_max, omega_max = sp.symbols(
    "v_L_max omega_L_max v_max omega_max", **_r)
K_f, rho_f = sp.symbols("K_f rho_f", **_r)
rho_1, rho_rdv, K_rdv, kappa = sp.symbols("rho_1 rho_rdv K_rdv kappa", **_r)
rho_2, k = sp.symbols("rho_2 k", **_r)
eta_bar = sp.Symbol("eta_bar", **_r)
delta_min, delta_max = sp.symbols("delta_min delta_max", **_r)

# Per-follower parameters: the value of follower i.
delta_i, Delta_i = sp.symbols("delta_i Delta_i", **_r)
lambda_i, Lambda_i = sp.symbols("lambda_i Lambda_i", **_r)
delta_tilde_i = sp.Symbol("delta_tilde_i", **_r)

# Time and state variables of the envelopes and bounds.
t, t0, t1 = sp.symbols("t t0 t1", **_r)
eps0, gamma0 = sp.symbols("eps0 gamma0", **_r)
z1_t0, z1_t1, z2_0 = sp.symbols("z1_t0 z1_t1 z2_0", **_r)
omega_L_hat = sp.Symbol("omega_L_hat", **_r)
d_ci = sp.Symbol("d_ci", **_r)
M = sp.Symbol("M", integer=True)

#: parameter key -> symbol, scalar parameters
SCALAR = {s.name: s for s in (
    d_min, d_max, v_L_max, omega_L_max, v_max, omega_max, K_f, rho_f, rho_1,
    rho_rdv, K_rdv, kappa, rho_2, k, eta_bar, delta_min, delta_max)}
#: parameter key -> symbol, per-follower parameters (lists in the dict)
FOLLOWER = {"delta": delta_i, "Delta": Delta_i, "lambda": lambda_i,
            "Lambda": Lambda_i, "delta_tilde": delta_tilde_i}


def denominator(variant):
    """Denominator of the robust control laws.

    Parameters
    ----------
    variant : {'literal', 'corrected'}
        ``'literal'``: ``1 - d_min`` as printed; ``'corrected'``: ``1 + d_min``,
        the smallest value of the gain factor ``1 + d`` of eq. 1.

    Returns
    -------
    sympy.Expr
        Dimensionless.

    References
    ----------
    Eq. 10, 12, 13, 16, 19 (denominator ``1 - d_min``); eq. 1 (factor ``1 + d``).
    """
    if variant == "literal":
        return 1 - d_min
    if variant == "corrected":
        return 1 + d_min
    raise ValueError(f"denominator variant {variant!r} is not 'literal' or 'corrected'")
