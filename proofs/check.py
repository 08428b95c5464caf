"""One entry point: check a parameter set against the paper.

:func:`check` evaluates the derived quantities, every admissibility
condition, the lemma inequalities and the joint feasibility;
:func:`margins_grid` evaluates the condition margins over a parameter grid
in one vectorized pass.
"""
from dataclasses import dataclass, field

import numpy as np
from hybrid.jsonio import dumps, to_jsonable

from . import bounds, conditions
from . import lemmas as _lemmas
from . import feasibility as _feasibility
from .params import validate, validate_variants
from .symbols import FOLLOWER

__all__ = ["CheckResult", "check", "derived", "margins_grid"]


@dataclass
class CheckResult:
    """Everything ``formation check`` reports.

    Attributes
    ----------
    params : dict
        Validated parameters (lists for per-follower values).
    variants : dict
        The complete variants dict used (missing keys filled with the
        ``paper`` scenario's readings, :data:`proofs.params.DEFAULT_VARIANTS`).
    derived : dict
        Derived quantities (:func:`derived`).
    conditions : list of Condition
    lemmas : list of LemmaResult
        Empty when not requested.
    feasibility : Feasibility or None
        ``None`` when not requested.
    """

    params: dict
    variants: dict
    derived: dict
    conditions: list
    lemmas: list = field(default_factory=list)
    feasibility: object = None

    @property
    def holds(self):
        """All admissibility conditions hold (what the exit status reports)."""
        return all(c.holds for c in self.conditions)

    @property
    def lemmas_hold(self):
        """All lemma checks hold."""
        return all(x.holds for x in self.lemmas)

    @property
    def failed(self):
        """Ids of the failing conditions."""
        return [c.id for c in self.conditions if not c.holds]

    def to_dict(self):
        """The document of ``formation check --json``, already JSON types.

        Non-finite numbers (``nan``, ``inf``: an overflowing bound, an
        undefined control law) become ``null`` under the project's one policy
        (:mod:`hybrid.jsonio`), and ``nonfinite`` lists their JSON paths
        (``"conditions/3/margin"``), so a ``null`` that stands for a
        non-finite number is told apart from one that means "undefined"
        (``derived``'s ``None`` entries).
        """
        nonfinite = []
        doc = to_jsonable({"variants": self.variants, "derived": self.derived,
                           "conditions": [c.to_dict() for c in self.conditions],
                           "lemmas": [x.to_dict() for x in self.lemmas],
                           "feasibility": None if self.feasibility is None else self.feasibility.to_dict(),
                           "holds": self.holds, "lemmas_hold": self.lemmas_hold}, nonfinite)
        doc["nonfinite"] = nonfinite
        return doc

    def to_json(self, indent=2):
        """The JSON document of ``formation check --json`` (:meth:`to_dict`), valid for every input."""
        return dumps(self.to_dict(), indent=indent)

    def table(self):
        """Plain-text table: id, equation, value, bound, margin, holds."""
        rows = [("id", "equation", "value", "bound", "margin", "holds")]
        for c in self.conditions:
            rows.append((c.id, c.equation, f"{c.value:.6g}", f"{c.bound:.6g}",
                         f"{c.margin:+.6g}", "yes" if c.holds else "NO"))
        widths = [max(len(r[j]) for r in rows) for j in range(6)]
        lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths)).rstrip() for r in rows]
        lines.insert(1, "  ".join("-" * w for w in widths))
        return "\n".join(lines)


def _num(x):
    x = np.asarray(x, float)
    if x.ndim:
        return [float(v) if np.isfinite(v) else None for v in x]
    return float(x) if np.isfinite(x) else None


def derived(vp, variants, ns=None):
    """Derived quantities of the paper at one parameter set.

    Parameters
    ----------
    vp : dict
        Validated parameters.
    variants : dict
        Complete variants dict.
    ns : dict, optional
        Namespace from :func:`proofs.conditions.namespace` (recomputed if
        absent).

    Returns
    -------
    dict
        ``T_f_bar``, ``T_rdv_bar``, ``t_ca`` [s]; ``t_ca_v_max`` [m]
        (the lower bound on ``lambda_i``); ``Delta`` [m] and ``Upsilon``
        (lists); ``rho_0`` and ``rho_0_needed`` [rad/s] at
        ``|omega_L_hat| = omega_L_max + eta_bar``; ``C_kpi``; ``bracket``
        (by ``M``); ``M`` (values considered).  ``None`` where undefined.

    References
    ----------
    After eq. 11, 12, 15, 20; eq. 10; Conjecture 5; section 3.4.
    """
    ns = conditions.namespace(vp) if ns is None else ns
    # huge finite inputs (v_max = 1e308) overflow to inf: reported as such, not warned
    with np.errstate(over="ignore", invalid="ignore"):
        return _derived(vp, variants, ns)


def _derived(vp, variants, ns):
    M_values = list(conditions.participants(vp["n_followers"], vp["n_obstacles"]))
    w_max = vp["omega_L_max"] + vp["eta_bar"]
    t_ca = bounds.t_ca(vp["k"], vp["rho_2"])
    br = bounds.bracket(variants["denominator"])
    return {
        "T_f_bar": _num(bounds.T_f_bar(vp["K_f"], vp["rho_f"])),
        "T_rdv_bar": _num(bounds.T_rdv_bar(vp["K_rdv"], vp["rho_rdv"])),
        "t_ca": _num(t_ca),
        "t_ca_v_max": _num(t_ca * vp["v_max"]),
        "Delta": _num(ns["Delta"]),
        "Upsilon": _upsilon(vp, t_ca),
        "rho_0": _num(bounds.rho_0(variants["denominator"])(w_max, vp["d_min"], vp["d_max"],
                                                             vp["eta_bar"])),
        "rho_0_needed": _num(bounds.rho_0_needed(w_max, vp["d_min"], vp["d_max"],
                                                 vp["eta_bar"], vp["rho_f"])),
        "C_kpi": _num(bounds.C_kpi(vp["k"])),
        "bracket": {f"M={m}": _num(br(m, vp["k"], vp["d_min"], vp["d_max"])) for m in M_values},
        "M": M_values,
    }


def _upsilon(vp, t_ca):
    """Upsilon_i per follower, None where Conjecture 5's denominator
    ``1 + lambda_i - t_ca v_max`` is not positive (the formula then gives a
    meaningless number, negative or infinite)."""
    values = bounds.Upsilon(vp["Lambda"], vp["lambda"], vp["k"], vp["rho_2"], vp["v_max"])
    ok = 1.0 + vp["lambda"] - t_ca * vp["v_max"] > 0
    return [float(v) if good and np.isfinite(v) else None for v, good in zip(values, ok)]


def check(params, variants=None, *, lemmas=True, feasibility=True):
    """Check a parameter set against the paper's conditions and lemmas.

    Parameters
    ----------
    params : dict
        Scenario parameters (docs/interfaces.md).
    variants : dict, optional
        Variant readings (docs/interfaces.md); missing keys take the
        ``paper`` scenario's readings (what the simulator runs) and are
        recorded in the result.
    lemmas : bool
        Run the lemma checks (:mod:`proofs.lemmas`, tenths of a second).
    feasibility : bool
        Run the joint-feasibility search (:mod:`proofs.feasibility`, seconds).

    Returns
    -------
    CheckResult

    Raises
    ------
    ParameterError
        The dict cannot be checked (missing key, non-number, wrong length).

    References
    ----------
    Sections 2-3 of the paper (each item names its equation).
    """
    vp = validate(params)
    variants = validate_variants(variants)
    spec_list = conditions.specs(variants, vp["n_followers"], vp["n_obstacles"])
    ns = conditions.namespace(vp)
    notes = {cid: f"{key} = {vp[key]:.6g}: section 4 default"
             for key, cid in (("delta_min", "delta_gt_delta_min"),
                              ("delta_max", "delta_lt_delta_max"))
             if key in vp["defaults"]}
    if "Delta" not in vp:
        notes["delta_lt_Delta"] = "Delta = delta + v_L_max T_f_bar"
    conds = conditions.evaluate(spec_list, ns, notes)
    M_values = tuple(conditions.participants(vp["n_followers"], vp["n_obstacles"]))
    lem = _lemmas.check_lemmas(vp, variants, M_values) if lemmas else []
    feas = _feasibility.feasibility(vp, spec_list) if feasibility else None
    shown = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
             for k, v in vp.items() if k != "defaults"}
    return CheckResult(shown, variants, derived(vp, variants, ns), conds, lem, feas)


def margins_grid(params, variants, grid):
    """Condition margins over a grid of parameter values.

    Parameters
    ----------
    params : dict
        Base parameters (docs/interfaces.md).
    variants : dict or None
    grid : dict of str to 1-D array_like
        Parameter name -> values; the grid is their outer product
        (``numpy.meshgrid(..., indexing='ij')``).  A per-follower name sets
        all followers to the same value.

    Returns
    -------
    dict of str to ndarray
        Condition id -> margin of shape ``(len(v1), len(v2), ...)``.

    Examples
    --------
    >>> m = margins_grid(p, None, {"K_f": np.linspace(1, 10, 200),
    ...                            "rho_f": np.logspace(-3, 0, 200)})  # doctest: +SKIP
    """
    vp = validate(params)
    variants = validate_variants(variants)
    names = list(grid)
    mesh = np.meshgrid(*(np.asarray(grid[n], float) for n in names), indexing="ij")
    scalars = {n: g for n, g in zip(names, mesh) if n not in FOLLOWER}
    followers = {n: g[None] for n, g in zip(names, mesh) if n in FOLLOWER}
    spec_list = conditions.specs(variants, vp["n_followers"], vp["n_obstacles"])
    shape = mesh[0].shape
    return {i: np.broadcast_to(m, shape) for i, m in
            conditions.margins(spec_list, conditions.namespace(vp, scalars, followers)).items()}
