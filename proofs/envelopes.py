"""Envelopes of the paper as functions of time, with numeric twins.

Each envelope is a :class:`proofs.formula.Formula`; its numeric twin
broadcasts over numpy arrays, so a trace's whole time axis is checked in one
call, e.g. ``eps_f_envelope(trace.t, t0, eps0, K_f, rho_f)``.  Envelopes that
start at a switching instant ``t0`` are ``nan`` for ``t < t0`` (no claim is
made there).  Times in s, angles in rad, distances in m.

References
----------
Guerra et al., IFAC MICNON 2015, eq. 11, 15, 17, 20 and Conjecture 5.
"""
import sympy as sp

from .bounds import T_eps0_f, T_eps0_rdv, T_rdv_bar
from .formula import Formula
from .symbols import (Delta_i, K_f, K_rdv, eps0, gamma0, rho_1, rho_2, rho_f,
                      rho_rdv, t, t0, t1, v_L_max, z1_t0, z1_t1, z2_0)

__all__ = ["eps_f_envelope", "eps_rdv_envelope", "z1_rdv_envelope",
           "gamma_envelope", "z1_bound", "z2_bound"]

Upsilon_i = sp.Symbol("Upsilon_i", real=True)


def _exp_envelope(K, rho, T_eps0):
    # eq. 11 and eq. 15 share the form: solution of d|e|/dt = -K|e| - rho,
    # which reaches zero at t0 + T_eps0 and stays there.
    decay = (sp.Abs(eps0) + rho / K) * sp.exp(K * (t0 - t)) - rho / K
    return sp.Piecewise((sp.nan, t < t0), (decay, t < t0 + T_eps0), (0, True))


eps_f_envelope = Formula("eps_f_envelope", _exp_envelope(K_f, rho_f, T_eps0_f.expr),
                         (t, t0, eps0, K_f, rho_f), """
Upper envelope of ``|eps_f(t)|`` under the following control.

``(|eps0| + rho_f/K_f) exp(K_f (t0 - t)) - rho_f/K_f`` for
``t0 <= t < t0 + T_eps0_f``, then ``0`` [rad].

Parameters
----------
t : array_like
    Time [s].
t0 : float
    Instant the control is switched on [s].
eps0 : float
    ``eps_f(t0)`` [rad], in ``[-pi, pi]``.
K_f, rho_f : float
    Gains of eq. 10 [1/s], [rad/s].

References
----------
Eq. 11.
""")

eps_rdv_envelope = Formula("eps_rdv_envelope",
                           _exp_envelope(K_rdv, rho_rdv, T_eps0_rdv.expr),
                           (t, t0, eps0, K_rdv, rho_rdv), """
Upper envelope of ``|eps_rdv(t)|`` under the rendezvous control.

``(|eps0| + rho_rdv/K_rdv) exp(K_rdv (t0 - t)) - rho_rdv/K_rdv`` for
``t0 <= t < t0 + T_eps0_rdv``, then ``0`` [rad].

Parameters
----------
t : array_like
    Time [s].
t0 : float
    Switch-on instant [s].
eps0 : float
    ``eps_rdv(t0)`` [rad].
K_rdv, rho_rdv : float
    Gains of eq. 14 [1/s], [rad/s].

References
----------
Eq. 15.
""")

_T1 = z1_t1 / rho_1
z1_rdv_envelope = Formula(
    "z1_rdv_envelope",
    sp.Piecewise((sp.nan, t < t0),
                 (z1_t0 + v_L_max * T_rdv_bar.expr, t <= t1),
                 (z1_t1 - rho_1 * (t - t1), t <= t1 + _T1),
                 (0, True)),
    (t, t0, t1, z1_t0, z1_t1, v_L_max, K_rdv, rho_rdv, rho_1), """
Upper envelope of the leader distance ``z_1i(t)`` under the rendezvous
control.

``z1_t0 + v_L_max T_rdv_bar`` on ``[t0, t1]`` (orientation phase),
``z1_t1 - rho_1 (t - t1)`` on ``[t1, t1 + T_1]``, ``T_1 = z1_t1/rho_1``, then
``0`` [m].

Parameters
----------
t : array_like
    Time [s].
t0, t1 : float
    Switch-on instant and first instant with ``|eps_rdv| <= kappa pi/2`` [s].
z1_t0, z1_t1 : float
    ``z_1i(t0)``, ``z_1i(t1)`` [m].
v_L_max : float
    Leader speed bound [m/s].
K_rdv, rho_rdv : float
    Orientation gains (through ``T_rdv_bar``).
rho_1 : float
    Distance decrease rate [m/s].

References
----------
Eq. 17.
""")

gamma_envelope = Formula("gamma_envelope",
                         sp.Piecewise((sp.nan, t < t0),
                                      (sp.Max(0, sp.Abs(gamma0) - rho_2 * (t - t0)), True)),
                         (t, t0, gamma0, rho_2), """
Upper envelope of ``|gamma_i(t)|`` under the avoidance control.

``max(0, |gamma0| - rho_2 (t - t0))`` [rad] (eq. 20 clipped at zero, where
the finite-time convergence leaves it).

Parameters
----------
t : array_like
    Time [s].
t0 : float
    Switch-on instant [s].
gamma0 : float
    ``gamma_i(t0)`` [rad].
rho_2 : float
    Gain of eq. 19 [rad/s].

References
----------
Eq. 20.
""")

z1_bound = Formula("z1_bound", sp.Max(Delta_i, sp.Abs(z1_t0)), (z1_t0, Delta_i), """
Conjecture 5's bound on ``|z_1i(t)|``: ``max(Delta_i, |z_1i(0)|)`` [m] for all
``t >= 0``.

References
----------
Conjecture 5.
""")

z2_bound = Formula("z2_bound", sp.Max(Upsilon_i, sp.Abs(z2_0)), (z2_0, Upsilon_i), """
Conjecture 5's bound on ``|z_2i(t)|``: ``max(Upsilon_i, |z_2i(0)|)``
(dimensionless) for all ``t >= 0``.

References
----------
Conjecture 5.
""")
