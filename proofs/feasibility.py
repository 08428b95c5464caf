"""Joint feasibility of the admissibility conditions.

The paper fixes some parameters (section 4: ``v_L_max, v_max, K_f, rho_f,
rho_1, rho_rdv, rho_2``, the range of ``delta_i``, and ``d_min, d_max``
through the disturbance model) and leaves the others open.  Can all
conditions hold at once when the open ones are chosen freely?  If not, a
"proof" resting on these assumptions is vacuous, and this module says which
conditions contradict each other.

Method
------
The free parameters are searched with ``scipy.optimize.differential_evolution``
(vectorized: a whole population is one call per condition), maximising the
smallest margin of a set of conditions; positive means the set is jointly
satisfiable, and the maximiser is the example.  For an infeasible set:

1. conditions that fail for every value of the free parameters (alone)
   are contradictions with the paper-fixed values;
2. among the rest, a deletion filter (Chinneck & Dravnieks, ORSA J. Comput.
   3(2), 1991) extracts an irreducible infeasible subset: conditions are
   dropped one at a time as long as the set stays infeasible; what remains
   is mutually contradictory, and each member is needed for the
   contradiction.  The members are removed and the filter repeated until
   the remaining conditions are satisfiable.

Infeasibility is decided by a global search, not proven: the report says so.
"""
from dataclasses import dataclass

import numpy as np

from .conditions import margins, namespace

__all__ = ["FREE", "RANGES", "Feasibility", "feasibility"]

#: parameters the paper leaves open (docs/design.md §9)
FREE = ("K_rdv", "kappa", "k", "lambda", "Lambda", "delta", "delta_tilde", "eta_bar",
        "omega_max")

#: search range and scale of each parameter that can be freed: (low, high,
#: 'log' | 'lin').  ``delta``'s range is wider than section 2's: that range is
#: a condition, so a contradiction with it shows up in the report.
RANGES = {"K_rdv": (1e-3, 1e3, "log"), "kappa": (1e-3, 1 - 1e-3, "lin"),
          "k": (1e-3, 1 - 1e-3, "lin"), "lambda": (1e-3, 1e3, "log"),
          "Lambda": (1e-3, 1e3, "log"), "delta_tilde": (1e-3, 1e3, "log"),
          "eta_bar": (0.0, 1.0, "lin"), "omega_max": (1e-3, 1e4, "log"),
          "delta": (1e-3, 1e3, "log"),
          "rho_rdv": (1e-3, 1e3, "log"), "rho_1": (1e-3, 1e3, "log"),
          "rho_2": (1e-3, 1e3, "log"), "K_f": (1e-3, 1e3, "log"),
          "rho_f": (1e-3, 1e3, "log"), "v_max": (1e-3, 1e3, "log")}
_PER_FOLLOWER = ("lambda", "Lambda", "delta", "delta_tilde")


@dataclass(frozen=True)
class Feasibility:
    """Result of :func:`feasibility`.

    Attributes
    ----------
    feasible : bool
        All conditions can hold at once (an example was found).
    example : dict
        Free-parameter values of the best point: satisfying every condition
        when ``feasible``, else every condition outside ``contradictions``.
    contradictions : list of dict
        ``{"conditions": [ids], "kind": "fixed" | "joint"}``: ``fixed`` when
        the condition fails for all values of the free parameters (it
        contradicts the paper-fixed values), ``joint`` for an irreducible set
        of conditions that cannot hold together.
    free : list of str
        The parameters searched.
    min_margin : float
        Smallest margin at ``example`` over the conditions it satisfies.
    method : str
    """

    feasible: bool
    example: dict
    contradictions: list
    free: list
    min_margin: float
    method: str

    def to_dict(self):
        return {"feasible": self.feasible, "example": self.example,
                "contradictions": self.contradictions, "free": self.free,
                "min_margin": float(self.min_margin), "method": self.method}


class _Search:
    """Vectorized objective over the free parameters."""

    def __init__(self, vp, spec_list, free):
        self.vp, self.specs = vp, spec_list
        n = vp["n_followers"]
        # followers differ only through fixed per-follower values; without
        # any (Delta derived), one common value per list is enough
        self.shared = "Delta" not in vp
        self.layout = []
        for key in free:
            lo, hi, scale = RANGES[key]
            width = 1 if (self.shared or key not in _PER_FOLLOWER) else n
            self.layout.append((key, lo, hi, scale, width))
        self.bounds = []
        for _key, lo, hi, scale, width in self.layout:
            b = (np.log10(lo), np.log10(hi)) if scale == "log" else (lo, hi)
            self.bounds += [b] * width

    def decode(self, X):
        """Population ``(dim, P)`` -> (scalars, followers) overrides."""
        scalars, followers, j = {}, {}, 0
        n = self.vp["n_followers"]
        for key, _lo, _hi, scale, width in self.layout:
            block = X[j:j + width]
            j += width
            val = 10.0 ** block if scale == "log" else block
            if key in _PER_FOLLOWER:
                followers[key] = np.broadcast_to(val, (n,) + val.shape[1:])
            else:
                scalars[key] = val[0]
        return scalars, followers

    def margins(self, X, ids=None):
        """Margins by condition id over a population ``(dim, P)``."""
        scalars, followers = self.decode(X)
        base = None if ids is None else {i.split("[")[0] if not i.startswith("bracket") else i
                                         for i in ids}
        chosen = [sp for sp in self.specs if base is None or sp.id in base]
        out = margins(chosen, namespace(self.vp, scalars, followers))
        return out if ids is None else {i: out[i] for i in ids}

    def encode(self):
        x = []
        for key, lo, hi, scale, width in self.layout:
            val = np.resize(np.atleast_1d(self.vp[key]), width).astype(float)
            val = np.clip(val, lo, hi)
            x += list(np.log10(np.maximum(val, 1e-300)) if scale == "log" else val)
        return np.clip(x, [b[0] for b in self.bounds], [b[1] for b in self.bounds])

    def example(self, x):
        scalars, followers = self.decode(np.asarray(x, float)[:, None])
        n = self.vp["n_followers"]
        out = {k: float(v[0]) for k, v in scalars.items()}
        out.update({k: [float(v[i, 0]) for i in range(n)] for k, v in followers.items()})
        return out


def _best(search, ids, seed, maxiter):
    ids = list(ids)

    def objective(X):
        m = search.margins(X, ids)
        stacked = np.stack([np.nan_to_num(m[i], nan=-1e9, neginf=-1e9) for i in ids])
        # cap positive margins: feasibility only needs their sign
        return -np.minimum(stacked, 1.0).min(axis=0)

    def stop(intermediate_result):
        return intermediate_result.fun < -1e-9

    import scipy.optimize   # loaded when a search runs (start-up time: issue 19)

    res = scipy.optimize.differential_evolution(
        objective, search.bounds, seed=seed, maxiter=maxiter, popsize=10, tol=0,
        polish=False, vectorized=True, updating="deferred", init="sobol",
        x0=search.encode(), callback=stop)
    return -float(res.fun), res.x


def feasibility(vp, spec_list, free=FREE, seed=0, maxiter=60):
    """Whether all conditions can hold when the free parameters are chosen.

    Parameters
    ----------
    vp : dict
        Validated parameters (:func:`proofs.params.validate`); the values of
        the free parameters only seed the search.
    spec_list : sequence of ConditionSpec
        From :func:`proofs.conditions.specs`.
    free : sequence of str
        Parameters to search (default :data:`FREE`), within :data:`RANGES`.
    seed : int
        Seed of the differential evolution (reproducible reports).
    maxiter : int
        Generations per search.

    Returns
    -------
    Feasibility

    References
    ----------
    Sections 2-4 (conditions); section 4 (fixed values).
    """
    free = [f for f in free if f in vp]
    search = _Search(vp, spec_list, free)
    ids = list(search.margins(search.encode()[:, None]))
    if search.shared:
        # identical followers: follower 0 stands for all of them
        ids = [i for i in ids if "[" not in i or i.endswith("[0]") or i.startswith("bracket")]
    import scipy.stats      # loaded when a search runs (start-up time: issue 19)

    sample = scipy.stats.qmc.Sobol(len(search.bounds), seed=seed).random(1024)
    sample = scipy.stats.qmc.scale(sample, *np.transpose(search.bounds))
    X = np.concatenate([sample.T, search.encode()[:, None]], axis=1)
    sampled = search.margins(X, ids)
    fixed, rest = [], []
    for i in ids:
        m = np.nan_to_num(sampled[i], nan=-np.inf)
        if np.ptp(m) == 0 and m[0] > 0:
            continue            # does not depend on the free parameters and holds
        if m.max() > 0 or _best(search, [i], seed, maxiter)[0] > 0:
            rest.append(i)
        else:
            fixed.append(i)
    contradictions = [{"conditions": [i], "kind": "fixed"} for i in fixed]
    value, x = _best(search, rest, seed, maxiter) if rest else (np.inf, search.encode())
    while value <= 0 and rest:
        core = list(rest)
        for i in list(core):
            trial = [j for j in core if j != i]
            if trial and _best(search, trial, seed, maxiter)[0] <= 0:
                core = trial
        contradictions.append({"conditions": core, "kind": "joint"})
        rest = [j for j in rest if j not in core]
        value, x = _best(search, rest, seed, maxiter) if rest else (np.inf, search.encode())
    method = ("differential evolution over " + ", ".join(free)
              + (" (one common value per follower list; follower 0 stands for all)"
                 if search.shared else "")
              + "; infeasibility is a search result, not a proof")
    return Feasibility(not contradictions, search.example(x), contradictions, free,
                       float(value) if np.isfinite(value) else 0.0, method)
