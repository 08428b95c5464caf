"""The lemmas' key inequalities, checked with a proof or a counterexample.

Each check substitutes the control law of the chosen variant into the
derivative of the Lyapunov function (or of the distance), forms the margin
``claimed bound - derivative`` and decides ``margin >= 0`` over the whole
domain with :func:`proofs.decide.decide`:

* disturbances ``d_1i, d_2i`` in ``[d_min, d_max]`` and estimation errors
  ``eta`` in ``[-eta_bar, eta_bar]`` enter affinely, so the vertices of that
  box decide;
* signs of the error angles are discrete variables (``eps = s*e``,
  ``e = |eps| > 0``), so ``sign`` and ``|.|`` become polynomial;
* estimates ``v_L_hat in [0, v_L_max + eta_bar]``,
  ``|omega_L_hat| <= omega_L_max + eta_bar`` and the errors ``eta`` are
  tied by reachability: the true leader velocity ``estimate + eta`` lies
  within its bounds. Where that constraint is linear and the margin jointly
  affine in the variables it ties, the check is decided over the reachable
  set itself (the vertices of a polytope, :attr:`proofs.decide.Problem.polytope`);
  elsewhere (``V_rdv``, ``V_f`` with the literal power ``rho_0``) the box is
  a superset of the reachable points and every counterexample says whether
  its leader velocity is reachable.

The argument text of each result states which part is proven (vertices and
closed-form interval minima) and which part is searched (grid + L-BFGS-B).

References
----------
Guerra et al., IFAC MICNON 2015: Lemma 1 (eq. 9-12), Lemma 2 (eq. 13-17),
Lemma 3 (eq. 19-20), the ``dW_ca/dt`` estimate of section 3.4.
"""
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import sympy as sp

from . import bounds
from .decide import Problem, decide
from .symbols import (SCALAR, K_f, K_rdv, d_max, d_min, delta_min, denominator,
                      eta_bar, k, kappa, omega_L_max, rho_1, rho_2, rho_f,
                      rho_rdv, v_L_max, v_max)

__all__ = ["LemmaResult", "LEMMAS", "check_lemma", "check_lemmas", "problem", "control_laws",
           "LAW_SYMBOLS"]

_r = dict(real=True)
e, s = sp.symbols("e s", **_r)            # |eps|, sign(eps)
d1, d2, eta = sp.symbols("d_1 d_2 eta", **_r)
w, s_w = sp.symbols("w s_w", **_r)        # |omega_L_hat|, its sign
v_hat = sp.Symbol("v_hat", **_r)          # v_L_hat
c, s_c = sp.symbols("c s_c", **_r)        # |C_alpha| or |S_alpha|, its sign
z, v = sp.symbols("z v", **_r)            # z_1i, v_i
b, dc = sp.symbols("b d_c", **_r)         # bearing-rate fraction, d_ci
m_j, v_j, d_j, gam = sp.symbols("c_j v_j d_j gamma", **_r)
Msym = sp.Symbol("M", **_r)

_PARAMS = tuple(SCALAR.values())
_SIGNS = (-1.0, 1.0)
_D_BOX = (d_min, d_max)


@dataclass(frozen=True)
class LemmaResult:
    """Verdict on one lemma inequality.

    Attributes
    ----------
    id : str
    lemma : str
        Which statement of the paper it belongs to.
    equation : str
    claim : str
        The inequality, in words and symbols.
    holds : bool
    proven : bool
        ``holds`` comes from vertices and closed-form minima (a proof up to
        rounding) rather than from a search.
    argument : str
        How the verdict was reached; what is proven and what is searched.
    counterexample : dict or None
        Values of the errors, disturbances and estimates where the claim
        fails (``None`` when it holds), with ``reachable`` telling whether the
        leader velocity implied by estimate + error is within its bounds.
    violation : float
        By how much the inequality fails there (0 when it holds; ``inf`` when
        the control law is undefined there).
    """

    id: str
    lemma: str
    equation: str
    claim: str
    holds: bool
    proven: bool
    argument: str
    counterexample: dict
    violation: float

    def to_dict(self):
        return {"id": self.id, "lemma": self.lemma, "equation": self.equation,
                "claim": self.claim, "holds": self.holds, "proven": self.proven,
                "argument": self.argument, "counterexample": self.counterexample,
                "violation": self.violation}


@dataclass(frozen=True)
class _Spec:
    id: str
    lemma: str
    equation: str
    claim: str
    problem: Problem
    report: tuple        # (name, sympy expr in the problem variables)
    note: str


def _omega_f(variants):
    """eq. 10 with eps_f = s e, omega_L_hat = s_w w."""
    D = denominator(variants["denominator"])
    # eq. 10's rho_0 with |omega_L_hat| = w (kept polynomial in w)
    rho_0 = bounds.rho_0(variants["denominator"]).expr.subs(sp.Abs(bounds.omega_L_hat), w)
    return (s_w * w + (K_f * e + rho_f + rho_0) * s) / D


def _v_f(variants):
    """eq. 12 with zeta = 1 (z_1i >= delta_tilde), eps_f = 0, C_alpha = s_c c."""
    D = denominator(variants["denominator"])
    return s_c * (eta_bar + d_max * v_hat) / D + v_hat


def _v_rdv(variants):
    """eq. 13 inside the heading cone, eps_rdv = e (cos is even), C_alpha = s_c c."""
    D = denominator(variants["denominator"])
    eta_sub = c * eta_bar if variants["eta_v"] == "bound" else 0   # replaces C_alpha eta_v
    return sp.cos(e) * (s_c * c * v_hat + eta_sub + rho_rdv) / D


def _omega_ca(variants):
    """eq. 19 with rho_ca at its lower bound v_max (1 + d_max)/d_ci, gamma_i = s e."""
    D = denominator(variants["denominator"])
    rho_ca = bounds.rho_ca_min.expr.subs(bounds.d_ci, dc)
    return -(rho_ca + rho_2) * s / D


def _vf(variants):
    D = denominator(variants["denominator"])
    omega_hat = s_w * w
    eps = s * e
    omega_i = _omega_f(variants)                                     # eq. 10
    dV = eps * (omega_hat + eta - omega_i * (1 + d2))                 # eq. 9
    margin = -K_f * e ** 2 - rho_f * e - dV
    prob = Problem(margin, ((s, _SIGNS), (s_w, _SIGNS)),
                   ((d2, *_D_BOX), (eta, -eta_bar, eta_bar), (w, 0, omega_L_max + eta_bar),
                    (e, 0, sp.pi)), _PARAMS,
                   reach=(s_w * w + eta, -omega_L_max, omega_L_max))
    return _Spec(
        "lemma1_V_f", "Lemma 1", "eq. 9-11",
        "dV_f/dt <= -K_f eps_f^2 - rho_f |eps_f| (eq. 11 solves d|eps_f|/dt = -K_f|eps_f| - rho_f)",
        prob, (("eps_f", s * e), ("omega_L_hat", s_w * w), ("eta_omega", eta), ("d_2i", d2)),
        f"control eq. 10 with denominator {D} and rho_0 "
        + ("a power (as printed)" if variants["denominator"] == "literal" else "a product"))


def _wf(variants):
    C = s_c * c
    v_i = _v_f(variants)                                             # eq. 12, zeta = 1, eps_f = 0
    dW_over_z = -(1 + d1) * v_i * C + (v_hat + eta) * C              # W_f derivative / z_1i
    prob = Problem(-dW_over_z, ((s_c, _SIGNS),),
                   ((c, 0, 1), (d1, *_D_BOX), (eta, -eta_bar, eta_bar),
                    (v_hat, 0, v_L_max + eta_bar)), _PARAMS,
                   reach=(v_hat + eta, 0, v_L_max))
    return _Spec(
        "lemma1_W_f", "Lemma 1", "sec. 3.2, eq. 12",
        "dW_f/dt <= 0 for z_1i > delta_tilde when eps_f = 0 (the paper states < 0; "
        "at C_alpha = 0 it is exactly 0)",
        prob, (("C_alpha", s_c * c), ("v_L_hat", v_hat), ("eta_v", eta), ("d_1i", d1)),
        "margin divided by z_1i > 0")


def _omega_rdv(variants, S, eps):
    # c = |S_alpha|
    head = -(S * v_hat + c * eta_bar + sp.sin(eps) * (1 + d_max) * v) / z   # eq. 14 and 16
    if variants["rendezvous_omega"] == "eq14":
        return head - rho_rdv * s - (K_rdv + (d_max - d_min) * sp.Abs(v) / z) * eps
    if variants["rendezvous_omega"] == "eq16":
        return head - (K_rdv + z / ((d_max - d_min) * sp.Abs(v))) * eps
    # corrected: divide by 1 + d_min, put sign(eps) on the robust terms and
    # dominate the unknown gain acting on S_alpha v_L_hat
    robust = (c * eta_bar + c * v_hat * (d_max - d_min) / (1 + d_min)) / z + rho_rdv
    return -(S * v_hat / z + s * robust + (1 + d_max) * v * sp.sin(eps) / z
             + K_rdv * eps) / (1 + d_min)


def _rdv_reach():
    """Reachability of a point of the rendezvous box, as one quantity <= 0:
    the true leader speed ``v_L_hat + eta`` lies in ``[0, v_L_max]``, and
    ``v_i`` is 0 outside the heading cone ``|eps_rdv| <= kappa pi/2`` (eq. 13)."""
    gate = sp.Abs(v) * sp.Max(0, e - kappa * sp.pi / 2)
    return (sp.Max(-(v_hat + eta), v_hat + eta - v_L_max, gate), -sp.oo, 0)


def _vrdv(variants):
    S = s_c * c
    eps = s * e
    omega_i = _omega_rdv(variants, S, eps)
    # eq. 1: theta_i' = (1 + d_2i) omega_i; alpha_i' = -(v_L S_alpha + (1 + d_1i) v_i sin eps)/z
    deps = (1 + d2) * omega_i + ((v_hat + eta) * S + (1 + d1) * v * sp.sin(eps)) / z
    margin = sp.expand((-K_rdv * e ** 2 - rho_rdv * e - eps * deps) * z)
    eta_term = eta_bar if variants["eta_v"] == "bound" else 0
    D = denominator(variants["denominator"])
    v_peak = (v_L_max + eta_bar + eta_term + rho_rdv) / D
    # eq. 13 is negative where C_alpha v_L_hat < -rho_rdv - C_alpha eta_v (a leader
    # moving away faster than rho_rdv): v_i then reaches (rho_rdv - v_L_max - eta_bar
    # - eta_term) / D. eq. 16 divides by |v_i| and is only defined for v_i > 0.
    if variants["rendezvous_omega"] == "eq16":
        v_lo = 1e-6 * v_peak
    else:
        v_lo = sp.Min(0, (rho_rdv - v_L_max - eta_bar - eta_term) / D)
    prob = Problem(margin, ((s, _SIGNS), (s_c, _SIGNS)),
                   ((c, 0, 1), (d1, *_D_BOX), (d2, *_D_BOX), (eta, -eta_bar, eta_bar),
                    (v_hat, 0, v_L_max + eta_bar), (v, v_lo, sp.Max(v_peak, 0)),
                    (z, sp.Max(delta_min, 1e-3), 100), (e, 0, sp.pi)), _PARAMS,
                   scale=z, reach=_rdv_reach())
    law = {"eq14": "eq. 14", "eq16": "eq. 16",
           "corrected": "eq. 14 corrected (divided by 1 + d_min, sign(eps) on |S_alpha| eta_bar, "
                        "robust term |S_alpha| v_L_hat (d_max-d_min)/(1+d_min))"}[
        variants["rendezvous_omega"]]
    return _Spec(
        "lemma2_V_rdv", "Lemma 2 (item 1)", "eq. 14-16",
        "dV_rdv/dt <= -2 K_rdv V_rdv - rho_rdv sqrt(2 V_rdv), i.e. "
        "eps dEps/dt <= -K_rdv eps^2 - rho_rdv |eps|",
        prob, (("eps_rdv", s * e), ("S_alpha", S), ("v_L_hat", v_hat), ("eta_v", eta),
               ("v_i", v), ("z_1i", z), ("d_1i", d1), ("d_2i", d2)),
        f"omega_i from {law}; derivative from eq. 1 including the factor (1 + d_2i) "
        "that the paper's dV_rdv/dt omits; margin multiplied by z_1i > 0; "
        "v_i free between the inf and the sup of eq. 13 (negative when v_L_max + eta_bar > "
        "rho_rdv; eq. 16 only v_i > 0), z_1i in [max(delta_min, 1e-3), 100] m; a point counts "
        "as reachable when v_L_hat + eta_v is in [0, v_L_max] and v_i = 0 outside the heading "
        "cone |eps_rdv| <= kappa pi/2 (v_i is not tied to its eq. 13 value, so the box is a "
        "superset)")


def _wrdv(variants):
    D = denominator(variants["denominator"])
    C = s_c * c
    eta_sub = c * eta_bar if variants["eta_v"] == "bound" else 0   # replaces C_alpha eta_v
    v_i = _v_rdv(variants)                                           # eq. 13, |eps| <= kappa pi/2
    dW_over_z = C * (v_hat + eta) - sp.cos(e) * v_i * (1 + d1)
    prob = Problem(-rho_1 - dW_over_z, ((s_c, _SIGNS),),
                   ((c, 0, 1), (d1, *_D_BOX), (eta, -eta_bar, eta_bar),
                    (v_hat, 0, v_L_max + eta_bar), (e, 0, kappa * sp.pi / 2)), _PARAMS,
                   reach=(v_hat + eta, 0, v_L_max))
    return _Spec(
        "lemma2_W_rdv", "Lemma 2 (item 2)", "eq. 13, 17",
        "dW_rdv/dt <= -rho_1 sqrt(2 W_rdv) = -rho_1 z_1i while |eps_rdv| <= kappa pi/2",
        prob, (("eps_rdv", e), ("C_alpha", C), ("v_L_hat", v_hat), ("eta_v", eta), ("d_1i", d1)),
        f"v_i from eq. 13 with eta_v -> {'|C_alpha| eta_bar' if eta_sub != 0 else '0'} "
        f"and denominator {D}; margin divided by z_1i > 0; the sign of eps_rdv does not "
        "enter (cos is even)")


def _vca(variants, moving_c, n_participants):
    D = denominator(variants["denominator"])
    gamma = s * e
    speed = v_max * (1 + d_max)
    omega_i = _omega_ca(variants)                                    # eq. 19, rho_ca at its lower bound
    reach = 2 * (Msym - 1) / Msym if moving_c else 1
    gbar_dot = b * reach * speed / dc
    dV = gamma * ((1 + d2) * omega_i - gbar_dot)
    margin = sp.expand((-rho_2 * e - dV) * dc)
    if moving_c:
        margin = margin.subs(Msym, n_participants)
    prob = Problem(margin, ((s, _SIGNS),),
                   ((d2, *_D_BOX), (b, -1, 1), (dc, 1e-3, 1e3), (e, 0, sp.pi)), _PARAMS,
                   scale=dc)
    if moving_c:
        return _Spec(
            "lemma3_V_ca_moving_c", "Lemma 3 (item 1)", "eq. 19-20",
            "dV_ca/dt <= -rho_2 sqrt(2 V_ca) with the motion of (x_c, y_c) counted",
            prob, (("gamma_i", gamma), ("d_2i", d2), ("d_ci", dc),
                   ("gamma_bar_dot", gbar_dot.subs(Msym, n_participants))),
            f"rho_ca at its eq. 19 lower bound; the bearing rate of (x_c, y_c) is bounded by "
            f"|p_c' - p_i'|/d_ci <= 2(M-1)/M v_max (1 + d_max)/d_ci with M = {n_participants} "
            "(attained when the other participants are robots at full speed across the bearing; "
            "obstacles and a slower leader make it smaller); margin multiplied by d_ci, "
            "d_ci in [1e-3, 1e3] m")
    return _Spec(
        "lemma3_V_ca", "Lemma 3 (item 1)", "eq. 19-20",
        "dV_ca/dt <= -rho_2 sqrt(2 V_ca) (eq. 20), bearing rate from robot i's own motion",
        prob, (("gamma_i", gamma), ("d_2i", d2), ("d_ci", dc),
               ("gamma_bar_dot", gbar_dot)),
        f"omega_i from eq. 19 with denominator {D}, rho_ca at its lower bound "
        "v_max (1 + d_max)/d_ci; |d gamma_bar/dt| <= v_max (1 + d_max)/d_ci as the paper "
        "accounts it; margin multiplied by d_ci, d_ci in [1e-3, 1e3] m")


def _dwca(variants, unconditional, M_values):
    B = bounds.bracket(variants["denominator"]).expr.subs(bounds.M, Msym)
    own = -(Msym - 1) / Msym * v_max * sp.cos(gam) * (1 + d1)     # j = i, v_i = v_max
    free = (Msym - 1) if unconditional else (Msym - 2)
    others = -free / Msym * v_j * m_j * (1 + d_j)                  # each j != i alike
    margin = v_max * B - (own + others)
    prob = Problem(margin, ((Msym, tuple(float(m) for m in M_values)),),
                   ((d1, *_D_BOX), (m_j, -1, 1), (v_j, 0, v_max), (d_j, *_D_BOX),
                    (gam, 0, k * sp.pi)), _PARAMS)
    hyp = ("all other participants unrestricted" if unconditional else
           "the paper's hypothesis: at least one other participant's term is <= 0")
    return _Spec(
        "dW_ca_estimate_unconditional" if unconditional else "dW_ca_estimate",
        "Lemma 3 (item 2)", "eq. 18 + sec. 3.4",
        "numerator of eq. 18 with eq. 19 <= v_max * bracket (the common factor "
        "(Lambda+1)/(1+d_ci)^2 > 0 dropped)",
        prob, (("M", Msym), ("gamma_i", gam), ("d_1i", d1), ("cos(theta_j - gamma_bar_i)", m_j),
               ("v_j", v_j), ("d_1j", d_j)),
        f"{hyp}; the sum over j != i is separable, so the worst case has every free term "
        "alike (one representative j); bracket with "
        + ("{1 - d_min} as printed" if variants["denominator"] == "literal" else
           "the worst factor of eq. 1"))


#: The symbols of :func:`control_laws`: ``e = |angle error|``, ``s`` its sign,
#: ``w = |omega_L_hat|``, ``s_w`` its sign, ``c = |C_alpha|`` or
#: ``|S_alpha|``, ``s_c`` its sign, ``v_hat = v_L_hat``, ``z = z_1i``,
#: ``v = v_i``, ``d_c = d_ci``; parameters are the symbols of
#: :mod:`proofs.symbols`.
LAW_SYMBOLS = {"e": e, "s": s, "w": w, "s_w": s_w, "c": c, "s_c": s_c, "v_hat": v_hat, "z": z,
               "v": v, "d_c": dc}


def control_laws(variants):
    """The control laws as the lemma checks use them (sympy).

    Parameters
    ----------
    variants : dict
        Complete variants dict.

    Returns
    -------
    dict of str to sympy.Expr
        ``omega_f`` (eq. 10), ``v_f`` (eq. 12 with ``zeta = 1`` on ``eps_f =
        0``), ``v_rdv`` (eq. 13 in the heading cone), ``omega_rdv`` (eq. 14,
        16 or the corrected law, with ``v_i`` free), ``omega_ca`` (eq. 19 with
        ``rho_ca`` at its lower bound), in :data:`LAW_SYMBOLS` and the
        parameter symbols. The simulator's numeric laws
        (``formation_model.following``, ``.rendezvous``, ``.avoidance``) are
        held equal to these by tests/proofs/test_twins.py.
    """
    return {"omega_f": _omega_f(variants), "v_f": _v_f(variants), "v_rdv": _v_rdv(variants),
            "omega_rdv": _omega_rdv(variants, s_c * c, s * e), "omega_ca": _omega_ca(variants)}


@lru_cache(maxsize=32)
def _specs_cached(variant_items, M_values):
    variants = dict(variant_items)
    return {x.id: x for x in (
        _vf(variants), _wf(variants), _vrdv(variants), _wrdv(variants),
        _vca(variants, False, None), _vca(variants, True, M_values[-1]),
        _dwca(variants, False, M_values), _dwca(variants, True, M_values))}


def _specs(variants, M_values):
    """Lemma specs by id, built once per key (their lazily lambdified twins live with them)."""
    return _specs_cached(tuple(sorted(variants.items())), tuple(M_values))


#: ids of the lemma checks, in report order
LEMMAS = ("lemma1_V_f", "lemma1_W_f", "lemma2_V_rdv", "lemma2_W_rdv", "lemma3_V_ca",
          "lemma3_V_ca_moving_c", "dW_ca_estimate", "dW_ca_estimate_unconditional")


def problem(lemma_id, variants, M_values=(2, 3)):
    """The :class:`proofs.decide.Problem` behind a lemma check (for inspection).

    Parameters
    ----------
    lemma_id : str
        One of :data:`LEMMAS`.
    variants : dict
        Complete variants dict.
    M_values : tuple of int
        Numbers of participants considered by the section 3.4 checks.

    Returns
    -------
    Problem
    """
    return _specs(variants, M_values)[lemma_id].problem


def _run(spec, values):
    dec = decide(spec.problem, values)
    prob = spec.problem
    if dec.proven:
        kind = "proven: " + dec.method
    else:
        kind = ("searched (evidence, not a proof): " if dec.holds else "searched: ") + dec.method
    scaled = "" if prob.scale == 1 else f" (margin scaled by {prob.scale}; violation reported unscaled)"
    joint = (f", those tied by reachability ({', '.join(map(str, prob.polytope))}) the vertices "
             "of the reachable polytope" if prob.polytope else "")
    argument = (f"{spec.note}. Affine in {', '.join(map(str, prob.affine)) or 'none'}: the "
                f"ends of their intervals decide (vertices){joint}. {kind}. Minimum margin "
                f"{dec.minimum:.6g}{scaled}.")
    if dec.holds:
        return LemmaResult(spec.id, spec.lemma, spec.equation, spec.claim, True, dec.proven,
                           argument, None, 0.0)
    num = {**{sym: dec.point[str(sym)] for sym in prob.variables}, **values}
    cx = {name: float(sp.N(expr.subs(num))) for name, expr in spec.report}
    if prob.reach:
        cx["reachable"] = dec.reachable
        if not dec.reachable and not prob.polytope:
            argument += (" No violating point with a reachable leader velocity was found; the "
                         "reported one lies in the superset box only.")
    if not np.isfinite(dec.violation):
        argument += " The control law is undefined (division by zero) at the reported point."
    return LemmaResult(spec.id, spec.lemma, spec.equation, spec.claim, False, dec.proven,
                       argument, cx, dec.violation)


def check_lemma(lemma_id, vp, variants, M_values):
    """Check one lemma inequality at a parameter set.

    Parameters
    ----------
    lemma_id : str
        One of :data:`LEMMAS`.
    vp : dict
        Validated parameters (:func:`proofs.params.validate`).
    variants : dict
        Complete variants dict.
    M_values : sequence of int
        Numbers of participants (:func:`proofs.conditions.participants`).

    Returns
    -------
    LemmaResult

    References
    ----------
    Lemma 1-3 and section 3.4 (see the result's ``equation``).
    """
    return _run(_specs(variants, M_values)[lemma_id],
                {sym: vp[name] for name, sym in SCALAR.items()})


def check_lemmas(vp, variants, M_values):
    """All lemma checks (:data:`LEMMAS`) at a parameter set.

    Returns
    -------
    list of LemmaResult
    """
    return [check_lemma(i, vp, variants, M_values) for i in LEMMAS]
