"""Decide ``margin(x) >= 0`` over a box: proof or counterexample.

A :class:`Problem` is a sympy margin (claimed right side minus left side of
an inequality, so ``>= 0`` means the claim holds at that point), discrete
variables (signs, numbers of participants) and box variables with bounds in
the parameter symbols.  :func:`decide` proceeds in three steps:

1. *Vertices.*  Each box variable in which the margin is affine (second
   derivative identically zero, checked symbolically) is restricted to the
   two ends of its interval.  A function affine in each such variable
   separately attains its minimum over the box at a vertex, so this step
   loses nothing.  When the problem declares a reachability constraint
   ``lo <= r <= hi`` with ``r`` linear in some affine variables and the
   margin *jointly* affine in them (:attr:`Problem.polytope`), the domain of
   those variables is the polytope box-and-slab, and the margin is decided
   over the vertices of that polytope instead: the reachable set itself, not
   box vertices filtered by reachability (issue 11).
2. *Exact interval minimum.*  When a single variable is left and the margin
   is a polynomial of degree <= 2 in it, its minimum over the interval is at
   an end or at the stationary point, computed in closed form.  Steps 1-2
   give a proof (up to floating-point rounding, ``tol``).
3. *Search.*  Otherwise the remaining variables are sampled on a grid and the
   best points are refined with ``scipy.optimize.minimize`` (L-BFGS-B, bounded).
   A negative minimum is a genuine counterexample; a non-negative one is
   evidence, not a proof, and the result says so.

The numeric twin of the margin is lambdified once per problem and evaluated
on all vertices and grid points in one vectorized call.
"""
import itertools
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import sympy as sp

__all__ = ["Problem", "Decision", "decide"]

GRID_BUDGET = 250_000   # margin evaluations of the vertex x grid step


@dataclass(frozen=True)
class Problem:
    """An inequality to decide over a box.

    Attributes
    ----------
    margin : sympy.Expr
        Right side minus left side of the claimed ``<=`` (possibly multiplied
        by ``scale`` > 0); ``>= 0`` holds.
    discrete : tuple of (sympy.Symbol, tuple of float)
        Variables taking finitely many values.
    box : tuple of (sympy.Symbol, sympy.Expr, sympy.Expr)
        Variables with their lower and upper bounds (expressions in
        parameter symbols).
    params : tuple of sympy.Symbol
        Parameter symbols the margin and the bounds may use.
    scale : sympy.Expr
        Positive factor the margin was multiplied by (to make it affine in a
        distance); the reported violation is divided by it.
    reach : tuple
        ``(expr, lo, hi)``: a quantity that must lie in ``[lo, hi]`` for a
        point to be reachable.  When :attr:`polytope` applies, only reachable
        points are considered; otherwise the box is a superset of the
        reachable points and counterexamples are taken reachable when one is
        found.
    """

    margin: sp.Expr
    discrete: tuple
    box: tuple
    params: tuple
    scale: sp.Expr = sp.Integer(1)
    reach: tuple = ()

    @cached_property
    def variables(self):
        return tuple(s for s, _ in self.discrete) + tuple(s for s, _, _ in self.box)

    @cached_property
    def affine(self):
        """Box variables in which the margin is affine (symbolic test)."""
        return tuple(s for s, _, _ in self.box
                     if sp.expand(sp.diff(self.margin, s, 2)) == 0)

    @cached_property
    def searched(self):
        return tuple(s for s, _, _ in self.box if s not in self.affine)

    @cached_property
    def quadratic(self):
        """Coefficients ``(c2, c1, c0)`` when one searched variable is left and
        the margin is a polynomial of degree <= 2 in it, else ``None``."""
        if len(self.searched) != 1:
            return None
        x = self.searched[0]
        expanded = sp.expand(self.margin)
        if not expanded.is_polynomial(x):
            return None
        poly = sp.Poly(expanded, x)
        if poly.degree() > 2:
            return None
        return tuple(poly.coeff_monomial(x ** p) for p in (2, 1, 0))

    @cached_property
    def polytope(self):
        """Affine variables the reachability constraint is linear in, when the
        margin is jointly affine in them (all mixed second derivatives zero)
        and the constraint's bounds are parameter expressions; else ``()``.

        Over the set ``{box} and {lo <= r <= hi}`` of those variables (a
        polytope), a jointly affine margin attains its minimum at a vertex.
        """
        if not self.reach:
            return ()
        expr, lo, hi = (sp.sympify(x) for x in self.reach)
        box_vars = {s for s, _, _ in self.box}
        used = tuple(s for s, _, _ in self.box if s in expr.free_symbols)
        if not used or any(s not in self.affine for s in used):
            return ()
        if (lo.free_symbols | hi.free_symbols) & (box_vars | set(self.variables)):
            return ()
        if not expr.is_polynomial(*used) or sp.Poly(expr, *used).total_degree() > 1:
            return ()
        if any(sp.diff(expr, x).free_symbols & box_vars for x in used):
            return ()
        if any(sp.expand(sp.diff(self.margin, a, b)) != 0 for a, b in itertools.combinations(used, 2)):
            return ()
        return used

    @cached_property
    def polytope_twin(self):
        """``(coefficients of r in the polytope variables, r at 0, lo, hi)`` as a
        function of the discrete variables and the parameters."""
        expr, lo, hi = (sp.sympify(x) for x in self.reach)
        used = self.polytope
        coeffs = [sp.diff(expr, x) for x in used]
        const = expr.subs({x: 0 for x in used})
        disc = tuple(s for s, _ in self.discrete)
        return sp.lambdify(disc + self.params, (coeffs, const, lo, hi), "numpy")

    @cached_property
    def twin(self):
        return sp.lambdify(self.variables + self.params, self.margin, "numpy")

    @cached_property
    def quadratic_twin(self):
        rest = tuple(v for v in self.variables if v not in self.searched)
        return sp.lambdify(rest + self.params, self.quadratic, "numpy")

    @cached_property
    def bound_twin(self):
        flat = [e for _, lo, hi in self.box for e in (lo, hi)]
        return sp.lambdify(self.params, flat, "numpy")

    @cached_property
    def terms_twin(self):
        # the margin's summands, to size the floating-point rounding at a point
        terms = sp.Add.make_args(sp.expand(self.margin))
        return sp.lambdify(self.variables + self.params, terms, "numpy")

    @cached_property
    def extra_twin(self):
        reach = self.reach or (sp.Integer(0), sp.Integer(0), sp.Integer(0))
        return sp.lambdify(self.variables + self.params, (self.scale,) + tuple(reach), "numpy")


@dataclass(frozen=True)
class Decision:
    """Outcome of :func:`decide`.

    Attributes
    ----------
    holds : bool
        ``min margin >= -tol``.
    minimum : float
        Smallest (scaled) margin found (``-inf`` where the expression is
        undefined).
    point : dict of str to float
        Where the reported point lies (variable name -> value): the worst
        reachable violation if there is one, else the overall minimum.
    violation : float
        ``-margin/scale`` at ``point`` when the claim fails, else 0.
    reachable : bool
        ``point`` satisfies the problem's ``reach`` constraint.
    proven : bool
        The minimum is exact (vertices + closed form), not searched.
    method : str
        How the minimum was obtained, for the proof object's argument.
    """

    holds: bool
    minimum: float
    point: dict
    violation: float
    reachable: bool
    proven: bool
    method: str


def _grid(lo, hi, n):
    # failures of finite-time inequalities sit at the ends of the intervals
    # (error -> 0, distance -> its bound), so the ends get a geometric cluster
    if hi <= lo:
        return np.array([lo])
    rel = np.array([1e-6, 1e-4, 1e-3, 1e-2])
    return np.unique(np.concatenate([np.linspace(lo, hi, n), lo + (hi - lo) * rel,
                                     hi - (hi - lo) * rel]))


def _evaluate(fn, args, variables, pvals, n):
    with np.errstate(all="ignore"):
        out = fn(*(args[v] for v in variables), *pvals)
    return np.broadcast_to(np.asarray(out, float), (n,)).copy()


def decide(problem, values, tol=1e-9, refine=5):
    """Minimise a problem's margin over its domain.

    Parameters
    ----------
    problem : Problem
    values : dict of sympy.Symbol to float
        Numeric parameter values (every symbol of ``problem.params``).
    tol : float
        Rounding tolerance, relative to ``1 + sum of |summands|`` of the margin
        at its minimum.
    refine : int
        Number of best samples refined with L-BFGS-B (search step only).

    Returns
    -------
    Decision
    """
    pvals = [float(values[s]) for s in problem.params]
    flat = problem.bound_twin(*pvals)
    bounds = {s: (float(flat[2 * j]), float(flat[2 * j + 1]))
              for j, (s, _, _) in enumerate(problem.box)}
    axes = {s: np.asarray(vals, float) for s, vals in problem.discrete}
    joint = problem.polytope
    for s in problem.affine:
        if s not in joint:
            axes[s] = np.unique(np.array(bounds[s]))
    points = list(itertools.product(*axes.values()))
    combos = np.array(points, float).reshape(len(points), len(axes))
    if joint:
        combos = _polytope_combos(problem, combos, list(axes), bounds, pvals)
        axes.update({s: None for s in joint})       # columns of the joint vertices
        if combos.shape[0] == 0:
            return Decision(True, float("inf"), {}, 0.0, True, True,
                            "the reachable set is empty (no point satisfies the reachability constraint)")
    searched = problem.searched
    n_comb = combos.shape[0]
    if not searched or problem.quadratic is not None:
        proven = True
        args = {s: combos[:, i] for i, s in enumerate(axes)}
        if not searched:
            m = _evaluate(problem.twin, args, problem.variables, pvals, n_comb)
            method = f"vertex enumeration ({n_comb} vertices{_joint_text(joint)})"
        else:
            x = searched[0]
            lo, hi = bounds[x]
            rest = [v for v in problem.variables if v not in searched]
            with np.errstate(all="ignore"):
                c2, c1, c0 = (np.broadcast_to(np.asarray(cf, float), (n_comb,))
                              for cf in problem.quadratic_twin(*(args[v] for v in rest), *pvals))
                xs = np.stack([np.full(n_comb, lo), np.full(n_comb, hi),
                               np.clip(np.where(c2 > 0, -c1 / (2 * c2), lo), lo, hi)])
                ms = c2 * xs ** 2 + c1 * xs + c0
            args = {s: np.tile(a, 3) for s, a in args.items()}
            args[x] = xs.ravel()
            m = ms.ravel()
            method = (f"vertex enumeration ({n_comb} vertices{_joint_text(joint)}) and the exact minimum of a "
                      f"polynomial of degree <= 2 in {x} on [{lo:.6g}, {hi:.6g}]")
    else:
        proven = False
        per_dim = max(3, int((GRID_BUDGET / n_comb) ** (1 / len(searched))))
        grids = np.meshgrid(*(_grid(*bounds[s], per_dim) for s in searched), indexing="ij")
        grids = [g.ravel() for g in grids]
        n_grid = grids[0].size
        args = {s: np.repeat(combos[:, i], n_grid) for i, s in enumerate(axes)}
        args.update({s: np.tile(grids[i], n_comb) for i, s in enumerate(searched)})
        m = _evaluate(problem.twin, args, problem.variables, pvals, n_grid * n_comb)
        method = (f"vertex enumeration in {', '.join(map(str, problem.affine)) or 'no variable'}"
                  f"{_joint_text(joint)} "
                  f"x a grid of about {per_dim}^{len(searched)} points in "
                  f"({', '.join(map(str, searched))}) clustered at the interval ends, best "
                  f"{refine} refined with L-BFGS-B")
    m = np.where(np.isnan(m), -np.inf, m)
    ok = _reachable(problem, args, pvals, m.size)
    if not proven:
        m = _refine(problem, args, m, ok, searched, bounds, pvals, refine)
        ok = _reachable(problem, args, pvals, m.size)
    with np.errstate(all="ignore"):
        sc = np.broadcast_to(np.asarray(problem.extra_twin(
            *(args[v] for v in problem.variables), *pvals)[0], float), m.shape)
    i_min = int(np.argmin(m))
    minimum = float(m[i_min])
    with np.errstate(all="ignore"):
        size = sum(abs(float(np.asarray(x, float))) for x in problem.terms_twin(
            *(float(args[v][i_min]) for v in problem.variables), *pvals))
    threshold = -tol * (1 + size) if np.isfinite(size) else 0.0
    holds = minimum >= threshold
    pool = np.flatnonzero(ok & (m < threshold))
    j = int(pool[np.argmin(m[pool])]) if pool.size else int(np.argmin(m))
    point = {str(v): float(args[v][j]) for v in problem.variables}
    violation = 0.0 if holds else (float("inf") if not np.isfinite(m[j]) else -float(m[j] / sc[j]))
    return Decision(holds, minimum, point, violation, bool(ok[j]), proven, method)


def _joint_text(joint):
    if not joint:
        return ""
    return (f"; ({', '.join(map(str, joint))}) over the vertices of the reachable polytope, "
            "not the box")


#: Absolute slack of the reachability test [units of the constrained
#: quantity]: vertices computed on the slab's faces meet it up to rounding.
REACH_SLACK = 1e-12


def _polytope_combos(problem, combos, cols, bounds, pvals):
    """Rows of ``combos`` (one per value of the other axes) times the vertices
    of the reachable polytope of :attr:`Problem.polytope` for that row.

    The polytope is the box of the joint variables cut by the slab
    ``lo <= a.x + b <= hi``: its vertices are the box vertices inside the slab
    and the points where a box edge crosses ``a.x + b = lo`` or ``= hi``.
    """
    joint = problem.polytope
    disc = [s for s, _ in problem.discrete]
    k = len(joint)
    box_lo = np.array([bounds[s][0] for s in joint])
    box_hi = np.array([bounds[s][1] for s in joint])
    corners = np.array(list(itertools.product(*zip(box_lo, box_hi))), float).reshape(-1, k)
    rows = []
    for row in combos:
        dvals = [row[cols.index(s)] for s in disc]
        coeffs, const, lo, hi = problem.polytope_twin(*dvals, *pvals)
        a = np.array([float(c) for c in coeffs])
        const, lo, hi = float(const), float(lo), float(hi)
        verts = [x for x in corners if lo - REACH_SLACK <= a @ x + const <= hi + REACH_SLACK]
        for j in range(k):
            if a[j] == 0:
                continue
            others = [i for i in range(k) if i != j]
            for fixed in itertools.product(*((box_lo[i], box_hi[i]) for i in others)):
                for level in (lo, hi):
                    if not np.isfinite(level):
                        continue
                    x = np.empty(k)
                    x[others] = fixed
                    x[j] = (level - const - sum(a[i] * x[i] for i in others)) / a[j]
                    if box_lo[j] <= x[j] <= box_hi[j]:
                        verts.append(x)
        if verts:
            verts = np.unique(np.array(verts), axis=0)
            rows.append(np.hstack([np.repeat(row[None, :], len(verts), axis=0), verts]))
    return np.vstack(rows) if rows else np.empty((0, combos.shape[1] + k))


def _reachable(problem, args, pvals, n):
    if not problem.reach:
        return np.ones(n, bool)
    with np.errstate(all="ignore"):
        extra = problem.extra_twin(*(args[v] for v in problem.variables), *pvals)
    r, lo, hi = (np.broadcast_to(np.asarray(a, float), (n,)) for a in extra[1:])
    return (r >= lo - REACH_SLACK) & (r <= hi + REACH_SLACK)


def _refine(problem, args, m, ok, searched, bounds, pvals, refine):
    # local minimisation from the best reachable and the best overall samples;
    # the result overwrites the sample it started from, so ``args`` and ``m``
    # stay consistent
    starts = list(np.argsort(np.where(ok, m, np.inf))[:refine]) + list(np.argsort(m)[:refine])
    box = [bounds[s] for s in searched]
    for idx in dict.fromkeys(int(i) for i in starts):
        if not np.isfinite(m[idx]):
            continue
        fixed = {v: float(args[v][idx]) for v in problem.variables if v not in searched}

        def f(y, fixed=fixed):
            full = {**fixed, **dict(zip(searched, y))}
            with np.errstate(all="ignore"):
                val = float(problem.twin(*(full[v] for v in problem.variables), *pvals))
            return val if np.isfinite(val) else 1e300

        import scipy.optimize   # loaded when a refinement runs (start-up time: issue 19)

        res = scipy.optimize.minimize(f, [float(args[s][idx]) for s in searched],
                                      method="L-BFGS-B", bounds=box)
        if res.fun < m[idx]:
            m[idx] = res.fun
            for s, y in zip(searched, res.x):
                args[s][idx] = y
    return m
