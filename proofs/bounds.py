"""The paper's derived quantities as sympy expressions with numeric twins.

Times in s, distances in m, angles in rad, gains in 1/s or rad/s as noted.
Each name below is a :class:`proofs.formula.Formula`: ``T_f_bar.expr`` is
the sympy expression, ``T_f_bar(K_f, rho_f)`` the vectorized twin.

References
----------
Guerra et al., IFAC MICNON 2015, section 3 (eq. 10-20, Lemma 2,
Conjecture 5).
"""
import sympy as sp

from .formula import Formula
from .symbols import (K_f, K_rdv, Lambda_i, M, d_ci, d_max, d_min,
                      delta_i, eps0, eta_bar, gamma0, k, lambda_i, omega_L_hat,
                      rho_1, rho_2, rho_f, rho_rdv, v_L_max, v_max, z1_t0,
                      z1_t1)

__all__ = ["T_eps0_f", "T_f_bar", "T_eps0_rdv", "T_rdv_bar", "t_rdv_bar",
           "T_rdv", "T_rdv_worst", "t_ca_gamma0", "t_ca", "Delta", "Upsilon",
           "rho_0_literal", "rho_0_corrected", "rho_0_needed", "rho_0",
           "rho_ca_min", "bracket", "dW_ca_bound", "C_kpi"]

pi = sp.pi

T_eps0_f = Formula("T_eps0_f", -sp.log(rho_f / (K_f * sp.Abs(eps0) + rho_f)) / K_f,
                   (eps0, K_f, rho_f), """
Orientation time of the following control from the initial error ``eps0``.

``T_eps0_f = -ln(rho_f / (K_f |eps0| + rho_f)) / K_f`` [s]; ``eps0`` [rad],
``K_f`` [1/s], ``rho_f`` [rad/s].

References
----------
After eq. 11 (``T^f_{eps0}``).
""")

T_f_bar = Formula("T_f_bar", sp.log(1 + K_f * pi / rho_f) / K_f, (K_f, rho_f), """
Worst-case orientation time of the following control.

``T_f_bar = ln(1 + K_f pi / rho_f) / K_f`` [s], the sup of ``T_eps0_f`` over
``eps0`` in ``[-pi, pi]``.

References
----------
After eq. 11 (``T_f bar``).
""")

T_eps0_rdv = Formula("T_eps0_rdv",
                     -sp.log(rho_rdv / (K_rdv * sp.Abs(eps0) + rho_rdv)) / K_rdv,
                     (eps0, K_rdv, rho_rdv), """
Orientation time of the rendezvous control from the initial error ``eps0``.

``T_eps0_rdv = -ln(rho_rdv / (K_rdv |eps0| + rho_rdv)) / K_rdv`` [s].

References
----------
After eq. 15 (``T^rdv_{eps0}``).
""")

T_rdv_bar = Formula("T_rdv_bar", sp.log(1 + K_rdv * pi / rho_rdv) / K_rdv,
                    (K_rdv, rho_rdv), """
Worst-case orientation time of the rendezvous control.

``T_rdv_bar = ln(1 + K_rdv pi / rho_rdv) / K_rdv`` [s].

References
----------
After eq. 15 (``T_rdv bar``).
""")

t_rdv_bar = Formula("t_rdv_bar", (z1_t1 - delta_i) / rho_1, (z1_t1, delta_i, rho_1), """
Travel time from the distance ``z1_t1`` [m] down to ``delta_i`` [m] at the
decrease rate ``rho_1`` [m/s].

``t_rdv_bar = (z_1i(t_1) - delta_i) / rho_1`` [s] (negative when
``z1_t1 < delta_i``: the rendezvous is then already finished).

References
----------
After eq. 17 (``t_rdv bar``).
""")

T_rdv = Formula("T_rdv", t_rdv_bar.expr + T_rdv_bar.expr,
                (z1_t1, delta_i, rho_1, K_rdv, rho_rdv), """
Worst-case duration of the rendezvous, ``T_rdv = t_rdv_bar + T_rdv_bar`` [s].

References
----------
Lemma 2 (item 3) and the text after eq. 17.
""")

T_rdv_worst = Formula("T_rdv_worst",
                      T_rdv.expr.subs(z1_t1, z1_t0 + v_L_max * T_rdv_bar.expr),
                      (z1_t0, delta_i, rho_1, K_rdv, rho_rdv, v_L_max), """
``T_rdv`` with ``z_1i(t_1)`` replaced by its bound
``z_1i(t_0) + v_L_max T_rdv_bar`` of eq. 17 [s].

References
----------
Eq. 17 and Lemma 2.
""")

t_ca_gamma0 = Formula("t_ca_gamma0", sp.Max(0, sp.Abs(gamma0) - k * pi) / rho_2,
                      (gamma0, k, rho_2), """
Time for the avoidance error to enter ``|gamma_i| <= k pi`` from ``gamma0``.

``t_ca^gamma0 = max(0, |gamma0| - k pi) / rho_2`` [s]; ``rho_2`` [rad/s].

References
----------
After eq. 20.
""")

t_ca = Formula("t_ca", (1 - k) * pi / rho_2, (k, rho_2), """
Worst-case orientation time of the avoidance control.

``t_ca = (1 - k) pi / rho_2`` [s], the sup of ``t_ca^gamma0``.

References
----------
After eq. 20.
""")

Delta = Formula("Delta", delta_i + v_L_max * T_f_bar.expr, (delta_i, v_L_max, K_f, rho_f), """
Following-zone radius ``Delta_i = delta_i + v_L_max T_f_bar`` [m].

References
----------
After eq. 11, before eq. 12.
""")

Upsilon = Formula("Upsilon",
                  (1 + Lambda_i) / (1 + lambda_i - t_ca.expr * v_max) - 1,
                  (Lambda_i, lambda_i, k, rho_2, v_max), """
Bound on the avoidance output ``z_2i`` of Conjecture 5 (dimensionless).

``Upsilon_i = (1 + Lambda_i) / (1 + lambda_i - t_ca v_max) - 1``; defined
only when ``1 + lambda_i - t_ca v_max > 0``.

References
----------
Conjecture 5.
""")

_exponent = (d_max - d_min) / (1 - d_min)
rho_0_literal = Formula("rho_0_literal", sp.Abs(omega_L_hat) ** _exponent + eta_bar,
                        (omega_L_hat, d_min, d_max, eta_bar), """
Robustness term of eq. 10 as printed: a power.

``rho_0 = |omega_L_hat|^((d_max - d_min)/(1 - d_min)) + eta_bar`` [rad/s].
The exponent makes the units inconsistent and, for ``|omega_L_hat| > 1``,
grows slower than the product the proof needs.

References
----------
After eq. 10.
""")

_r_max = (1 + d_max) / (1 + d_min)
rho_0_corrected = Formula("rho_0_corrected",
                          sp.Abs(omega_L_hat) * (d_max - d_min) / (1 + d_min) + eta_bar,
                          (omega_L_hat, d_min, d_max, eta_bar), """
Robustness term of eq. 10 read as a product (the corrected reading).

``rho_0 = |omega_L_hat| (d_max - d_min)/(1 + d_min) + eta_bar`` [rad/s].  With
the denominator ``1 + d_min`` the gain ratio ``r = (1 + d_2i)/(1 + d_min)``
lies in ``[1, r_max]``, ``r_max - 1 = (d_max - d_min)/(1 + d_min)``, and this
``rho_0`` dominates the uncompensated ``(r - 1)|omega_L_hat| + eta_bar``.

References
----------
After eq. 10; Lemma 1.
""")

rho_0_needed = Formula("rho_0_needed",
                       sp.Max(eta_bar, (1 - 1 / _r_max) * (sp.Abs(omega_L_hat) - rho_f)
                              + eta_bar / _r_max),
                       (omega_L_hat, d_min, d_max, eta_bar, rho_f), """
Smallest ``rho_0`` with which Lemma 1's inequality holds (denominator
``1 + d_min``).

Dividing ``dV_f/dt + K_f eps^2 + rho_f |eps|`` by ``|eps|`` and taking the worst
sign of ``eps``, of ``eta_omega`` and ``|eps| -> 0`` leaves
``(r - 1)(|omega_L_hat| - rho_f) + eta_bar - r rho_0 <= 0`` for every
``r in [1, r_max]``; the left side is monotone in ``1/r``, so
``rho_0 >= max(eta_bar, (1 - 1/r_max)(|omega_L_hat| - rho_f) + eta_bar/r_max)``
[rad/s].  The product reading :data:`rho_0_corrected` is above this value.

References
----------
Eq. 9-10, Lemma 1.
""")


def rho_0(variant):
    """``rho_0`` of eq. 10 for a ``denominator`` variant.

    Parameters
    ----------
    variant : {'literal', 'corrected'}

    Returns
    -------
    Formula
        :data:`rho_0_literal` (power) or :data:`rho_0_corrected` (product).

    References
    ----------
    After eq. 10.
    """
    return {"literal": rho_0_literal, "corrected": rho_0_corrected}[variant]


rho_ca_min = Formula("rho_ca_min", v_max * (1 + d_max) / d_ci, (v_max, d_max, d_ci), """
Lower bound on the avoidance gain, ``rho_ca >= v_max (1 + d_max) / d_ci``
[rad/s]; ``d_ci`` [m] is the distance to the point ``(x_c, y_c)``.

References
----------
Eq. 19.
""")

C_kpi = Formula("C_kpi", sp.cos(k * pi), (k,), """
``C_{k pi} = cos(k pi)`` (dimensionless).

References
----------
Section 3.4, after eq. 20.
""")


def _bracket_expr(variant):
    if variant == "literal":
        head = C_kpi.expr * (1 - d_min)
    else:
        # sup over |gamma_i| <= k pi and d_1i of -cos(gamma_i)(1 + d_1i):
        # cos(gamma_i) >= C_kpi, and the worst d_1i depends on the sign of C_kpi
        head = sp.Min(C_kpi.expr * (1 + d_min), C_kpi.expr * (1 + d_max))
    return -(M - 1) / M * head + (M - 2) / M * (1 + d_max)


_brackets = {v: Formula("bracket", _bracket_expr(v), (M, k, d_min, d_max), "")
             for v in ("literal", "corrected")}


def bracket(variant):
    """Square bracket of the ``dW_ca/dt`` estimate of section 3.4.

    ``-(M-1)/M C_{k pi} {1 - d_min} + (M-2)/M {1 + d_max}`` as printed
    (``'literal'``), or with ``{1 - d_min}`` replaced by the worst factor
    ``min(C (1 + d_min), C (1 + d_max)) / C`` of eq. 1 (``'corrected'``).
    Dimensionless; ``M`` is the number of participants (robot ``i``
    included).  ``W_ca`` decreases when it is negative.

    Parameters
    ----------
    variant : {'literal', 'corrected'}
        ``denominator`` variant.

    Returns
    -------
    Formula
        Arguments ``(M, k, d_min, d_max)``.

    References
    ----------
    Section 3.4, estimate of ``dW_ca/dt`` after eq. 20.
    """
    return _brackets[variant]


_dW = {v: Formula("dW_ca_bound",
                  v_max * (Lambda_i + 1) / (1 + d_ci) ** 2 * _brackets[v].expr,
                  (M, k, d_min, d_max, v_max, Lambda_i, d_ci), "")
       for v in ("literal", "corrected")}


def dW_ca_bound(variant):
    """Upper estimate of ``dW_ca/dt`` of section 3.4 [1/s].

    ``v_max (Lambda_i + 1)/(1 + d_ci)^2 * bracket``.

    Parameters
    ----------
    variant : {'literal', 'corrected'}

    Returns
    -------
    Formula
        Arguments ``(M, k, d_min, d_max, v_max, Lambda_i, d_ci)``.

    References
    ----------
    Eq. 18 with eq. 19, section 3.4.
    """
    return _dW[variant]
