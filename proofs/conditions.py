"""Admissibility conditions of the paper as sympy relations with margins.

A condition is ``value OP bound`` with ``OP`` one of ``<, <=, >, >=``; its
*margin* is the signed distance to the boundary, positive when the condition
holds (``value - bound`` for ``>``, ``bound - value`` for ``<``).  Conditions
are expressed in the parameter symbols of :mod:`proofs.symbols`, with the
derived quantities (``T_f_bar``, ``t_ca``, ...) substituted, and lambdified
once per (variants, number of participants); evaluation broadcasts over
numpy arrays, so a whole parameter grid or an optimiser's population costs
one call per condition.

Each condition has a ``source``: ``'stated'`` when the paper writes it,
``'needed'`` when the paper's argument uses it without stating it (the speed
bounds of section 2 applied to the control laws, the compatibility of
``delta_i`` with ``lambda_i``).

References
----------
Guerra et al., IFAC MICNON 2015, sections 2-3.
"""
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import sympy as sp

from . import bounds
from .symbols import (FOLLOWER, SCALAR, Delta_i, K_f, K_rdv, Lambda_i, d_max,
                      d_min, delta_i, delta_max, delta_min, delta_tilde_i,
                      denominator, eta_bar, k, kappa, lambda_i, omega_L_max,
                      omega_max, rho_1, rho_2, rho_f, rho_rdv, v_L_max, v_max)

__all__ = ["ConditionSpec", "Condition", "specs", "namespace", "margins",
           "evaluate", "participants"]

_OPS = {">": sp.StrictGreaterThan, ">=": sp.GreaterThan,
        "<": sp.StrictLessThan, "<=": sp.LessThan}
_ARGS = tuple(SCALAR.values()) + tuple(FOLLOWER.values())
_ARG_KEYS = tuple(SCALAR) + tuple(FOLLOWER)


def _signed_margin(op, value, bound):
    # sympy expressions and numpy arrays alike
    return value - bound if op in (">", ">=") else bound - value


@dataclass(frozen=True)
class ConditionSpec:
    """One admissibility condition, symbolic.

    Attributes
    ----------
    id : str
        Short identifier; per-follower conditions are reported as ``id[i]``
        with ``i`` the 0-based index into the parameter lists.
    equation : str
        Where the paper states (or needs) it.
    meaning : str
        One line.
    value, bound : sympy.Expr
        The two sides of ``value OP bound``.
    op : {'<', '<=', '>', '>='}
    per_follower : bool
        Evaluated once per follower.
    source : {'stated', 'needed'}
    note : str
        Extra text for the report's detail column.
    """

    id: str
    equation: str
    meaning: str
    value: sp.Expr
    op: str
    bound: sp.Expr
    per_follower: bool = False
    source: str = "stated"
    note: str = ""
    _twin: object = field(default=None, repr=False, compare=False)

    @property
    def relation(self):
        """The condition as a sympy relation (``value OP bound``)."""
        return _OPS[self.op](self.value, self.bound, evaluate=False)

    @property
    def margin(self):
        """Signed margin as a sympy expression (positive = holds)."""
        return _signed_margin(self.op, self.value, self.bound)

    @property
    def strict(self):
        return self.op in ("<", ">")


@dataclass(frozen=True)
class Condition:
    """An evaluated admissibility condition.

    Attributes
    ----------
    id, equation, meaning, source : str
        As in :class:`ConditionSpec` (``id`` with ``[i]`` per follower).
    value, bound, margin : float
        Numbers of ``value OP bound``; ``margin > 0`` (``>= 0`` for non-strict
        relations) means the condition holds.  ``nan`` when undefined.
    holds : bool
    detail : str
        The relation with its numbers and any note.
    follower : int or None
        0-based follower index for per-follower conditions.
    """

    id: str
    equation: str
    meaning: str
    value: float
    bound: float
    margin: float
    holds: bool
    detail: str
    source: str = "stated"
    follower: int = None

    def to_dict(self):
        """Plain fields; numbers may be non-finite (serialize with :mod:`hybrid.jsonio`)."""
        return {"id": self.id, "equation": self.equation, "meaning": self.meaning,
                "value": self.value, "bound": self.bound, "margin": self.margin, "holds": self.holds,
                "detail": self.detail, "source": self.source, "follower": self.follower}


def participants(n_followers, n_obstacles):
    """Values of ``M`` that can occur in section 3.4.

    ``M`` counts robot ``i`` and the robots/obstacles in its ``lambda`` zone:
    ``2 <= M <= N + N_o`` with ``N = n_followers + 1`` robots (leader
    included).

    Returns
    -------
    range

    References
    ----------
    Section 3.4 (``0 < M <= N + N_o``).
    """
    return range(2, n_followers + 1 + n_obstacles + 1)


def _spec_list(variants, M_values):
    D = denominator(variants["denominator"])
    pi = sp.pi
    t_ca = bounds.t_ca.expr
    cos2 = sp.cos(kappa * pi / 2) ** 2
    v_hat_max = v_L_max + eta_bar                   # sup of v_L_hat = v_L - eta_v
    omega_hat_max = omega_L_max + eta_bar           # sup of |omega_L_hat|
    eta_term = eta_bar if variants["eta_v"] == "bound" else 0
    rho_0_max = bounds.rho_0(variants["denominator"]).expr.subs(
        bounds.omega_L_hat, omega_hat_max)
    S = ConditionSpec
    out = [
        S("d_min_gt_minus1", "sec. 2", "disturbance keeps the input gain 1 + d positive",
          d_min, ">", -1),
        S("d_min_le_d_max", "sec. 2", "disturbance interval not empty", d_min, "<=", d_max),
        S("v_L_max_le_v_max", "sec. 2", "followers can outrun the leader", v_L_max, "<=", v_max),
        S("omega_L_max_le_omega_max", "sec. 2", "followers can out-turn the leader",
          omega_L_max, "<=", omega_max),
        S("v_L_nonneg", "sec. 2", "leader moves forward (0 <= v_L <= v_L_max)",
          v_L_max, ">=", 0, note="the path itself is checked by formation_model"),
        S("eta_bar_nonneg", "sec. 3.1", "estimation error bound is a bound", eta_bar, ">=", 0),
        S("K_f_pos", "eq. 10", "following gain", K_f, ">", 0),
        S("rho_f_pos", "eq. 10", "following finite-time gain", rho_f, ">", 0),
        S("rho_1_pos", "eq. 13", "rendezvous distance decrease rate", rho_1, ">", 0),
        S("rho_rdv_pos", "eq. 14", "rendezvous finite-time gain", rho_rdv, ">", 0),
        S("K_rdv_pos", "eq. 14", "rendezvous gain", K_rdv, ">", 0),
        S("rho_2_pos", "eq. 19", "avoidance finite-time gain", rho_2, ">", 0),
        S("kappa_gt_0", "eq. 13", "rendezvous heading cone not empty", kappa, ">", 0),
        S("kappa_lt_1", "eq. 13", "rendezvous heading cone narrower than pi", kappa, "<", 1),
        S("k_gt_0", "eq. 19", "avoidance heading cone not empty", k, ">", 0, source="needed"),
        S("k_lt_1", "eq. 19-20", "t_ca = (1-k) pi / rho_2 positive", k, "<", 1, source="needed"),
        S("rho_rdv_eq13", "eq. 13",
          "rendezvous gain dominates the leader speed in the heading cone",
          rho_rdv, ">", (v_hat_max + eta_bar) / cos2 + rho_1,
          note="v_L_hat replaced by its sup v_L_max + eta_bar"),
        S("rho_1_le_speed_gap", "eq. 13, 17 + sec. 2",
          "distance can shrink at rate rho_1: (1 + d_min) v_max >= v_L_max + rho_1",
          v_L_max + rho_1, "<=", (1 + d_min) * v_max, source="needed"),
        S("v_rdv_le_v_max", "eq. 13 + sec. 2", "rendezvous speed within the follower bound",
          (v_hat_max + eta_term + rho_rdv) / D, "<=", v_max, source="needed",
          note="sup of eq. 13 over eps_rdv, C_alpha, v_L_hat"),
        S("v_f_le_v_max", "eq. 12 + sec. 2", "following speed within the follower bound",
          sp.Max(eta_bar, sp.Abs(eta_bar + d_max * v_hat_max)) / D + v_hat_max,
          "<=", v_max, source="needed", note="sup of eq. 12 over v_L_hat"),
        S("omega_f_le_omega_max", "eq. 10 + sec. 2", "following turn rate within the follower bound",
          (omega_hat_max + K_f * pi + rho_f + rho_0_max) / D, "<=", omega_max, source="needed",
          note="eq. 10 at |eps_f| = pi, |omega_L_hat| = omega_L_max + eta_bar"),
    ]
    for m in M_values:
        out.append(S(f"bracket_neg[M={m}]", "sec. 3.4",
                     f"dW_ca/dt estimate negative with M = {m} participants",
                     bounds.bracket(variants["denominator"]).expr.subs(bounds.M, m), "<", 0,
                     note=(f"d = 0 reduces it to cos(k pi) > {m - 2}/{m - 1}"
                           + (" i.e. k < 1/2" if m == 2 else ""))))
    out += [
        S("lambda_pos", "sec. 3", "safety radius positive", lambda_i, ">", 0, True),
        S("lambda_lt_Lambda", "sec. 3", "avoidance hysteresis band not empty",
          lambda_i, "<", Lambda_i, True),
        S("delta_lt_Delta", "sec. 3", "following hysteresis band not empty",
          delta_i, "<", Delta_i, True),
        S("delta_gt_delta_min", "sec. 2", "entry radius above the collision distance",
          delta_i, ">", delta_min, True),
        S("delta_lt_delta_max", "sec. 2", "entry radius below its formation-size bound",
          delta_i, "<", delta_max, True),
        S("delta_lt_delta_tilde", "sec. 3.2", "zeta ramp of eq. 12 well ordered",
          delta_i, "<", delta_tilde_i, True),
        S("lambda_gt_tca_vmax", "sec. 3.4", "no collision while the avoidance control turns",
          lambda_i, ">", t_ca * v_max, True),
        S("Upsilon_defined", "Conj. 5", "Upsilon_i finite and positive denominator",
          1 + lambda_i - t_ca * v_max, ">", 0, True),
        S("delta_gt_lambda", "sec. 3 (eq. 8)",
          "follower reaches delta_i of the leader without entering its lambda zone",
          delta_i, ">", lambda_i, True, source="needed"),
    ]
    return out


@lru_cache(maxsize=64)
def _specs_cached(variant_items, M_values):
    variants = dict(variant_items)
    compiled = []
    for spec in _spec_list(variants, M_values):
        twin = sp.lambdify(_ARGS, (spec.value, spec.bound), "numpy")
        compiled.append(ConditionSpec(**{**spec.__dict__, "_twin": twin}))
    return tuple(compiled)


def specs(variants, n_followers, n_obstacles):
    """The admissibility conditions for a set of variants.

    Parameters
    ----------
    variants : dict
        Complete variants dict (:func:`proofs.params.validate_variants`).
    n_followers, n_obstacles : int
        Fix the values of ``M`` of the bracket conditions.

    Returns
    -------
    tuple of ConditionSpec
        Lambdified once and cached.

    References
    ----------
    Sections 2-3 (see each spec's ``equation``).
    """
    return _specs_cached(tuple(sorted(variants.items())),
                         tuple(participants(n_followers, n_obstacles)))


def namespace(vp, scalars=None, followers=None):
    """Numeric values of every parameter symbol, broadcast to a common shape.

    Parameters
    ----------
    vp : dict
        Validated parameters (:func:`proofs.params.validate`).
    scalars : dict of str to array_like, optional
        Replacements of scalar parameters, broadcast together to a shape ``S``.
    followers : dict of str to array_like, optional
        Replacements of per-follower parameters, shape ``(n_followers, *S)``
        or broadcastable to it.

    Returns
    -------
    dict
        Parameter key -> array; scalars of shape ``S``, per-follower values of
        shape ``(n_followers, *S)``.  ``Delta`` is ``delta + v_L_max T_f_bar``
        (after eq. 12) unless given.
    """
    scalars = {key: np.asarray(v, float) for key, v in (scalars or {}).items()}
    followers = {key: np.asarray(v, float) for key, v in (followers or {}).items()}
    n = vp["n_followers"]
    shape = np.broadcast_shapes(*(v.shape for v in scalars.values()),
                                *(v.shape[1:] for v in followers.values() if v.ndim))
    ns = {}
    for key in SCALAR:
        ns[key] = np.broadcast_to(scalars.get(key, vp[key]), shape)
    pad = (1,) * len(shape)
    for key in FOLLOWER:
        if key in followers:
            ns[key] = np.broadcast_to(followers[key].reshape(
                followers[key].shape + (1,) * (1 + len(shape) - followers[key].ndim))
                if followers[key].ndim else followers[key], (n,) + shape)
        elif key in vp:
            ns[key] = np.broadcast_to(vp[key].reshape((n,) + pad), (n,) + shape)
    if "Delta" not in ns:
        ns["Delta"] = bounds.Delta(ns["delta"], ns["v_L_max"], ns["K_f"], ns["rho_f"])
    return ns


def _raw(spec, ns):
    with np.errstate(all="ignore"):
        value, bound = spec._twin(*(ns[key] for key in _ARG_KEYS))
    shape = ns["delta"].shape if spec.per_follower else ns["K_f"].shape
    value = np.broadcast_to(np.asarray(value, float), shape)
    bound = np.broadcast_to(np.asarray(bound, float), shape)
    return value, bound, _signed_margin(spec.op, value, bound)


def margins(spec_list, ns):
    """Margins of every condition over the namespace's shape.

    Parameters
    ----------
    spec_list : sequence of ConditionSpec
    ns : dict
        From :func:`namespace`.

    Returns
    -------
    dict of str to ndarray
        ``id`` (``id[i]`` per follower) -> margin, shape ``S``; ``nan`` where
        undefined.
    """
    out = {}
    for spec in spec_list:
        margin = _raw(spec, ns)[2]
        if spec.per_follower:
            for i in range(margin.shape[0]):
                out[f"{spec.id}[{i}]"] = margin[i]
        else:
            out[spec.id] = margin
    return out


def _holds(spec, margin):
    return bool(margin > 0) if spec.strict else bool(margin >= 0)


def evaluate(spec_list, ns, notes=None):
    """Evaluate conditions at one parameter set.

    Parameters
    ----------
    spec_list : sequence of ConditionSpec
    ns : dict
        From :func:`namespace` with scalar shape ``()``.
    notes : dict of str to str, optional
        Extra detail text by spec id (e.g. which values are defaults).

    Returns
    -------
    list of Condition
    """
    notes = notes or {}
    out = []
    for spec in spec_list:
        value, bound, margin = _raw(spec, ns)
        rows = [(None, value, bound, margin)] if not spec.per_follower else \
            [(i, value[i], bound[i], margin[i]) for i in range(value.shape[0])]
        for i, v, b, m in rows:
            v, b, m = float(v), float(b), float(m)
            text = f"{v:.6g} {spec.op} {b:.6g}"
            extra = "; ".join(x for x in (spec.note, notes.get(spec.id, "")) if x)
            out.append(Condition(
                id=spec.id if i is None else f"{spec.id}[{i}]",
                equation=spec.equation, meaning=spec.meaning, value=v, bound=b,
                margin=m, holds=_holds(spec, m), detail=text + (f" ({extra})" if extra else ""),
                source=spec.source, follower=i))
    return out
