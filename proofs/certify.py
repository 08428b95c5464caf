"""Certified admissibility: interval branch-and-prune over boxes of parameters.

Where :mod:`proofs.feasibility` searches for a parameter set satisfying every
admissibility condition, this module *proves*: a box of the open parameters
is bisected until every piece is

``inside``
    every condition's margin enclosure is positive (``>= 0`` for non-strict
    relations) and every operation is defined on the whole piece, so each
    point of it is admissible;
``outside``
    one condition's margin enclosure is ``<= 0`` (``< 0`` for non-strict
    relations, or empty: undefined everywhere), so no point of it is
    admissible, and that condition is named;
``boundary``
    neither, at the resolution: each side is narrower than ``EPS`` times
    its range (in log10 for a log-scaled range).

Enclosures come from codac (``AnalyticFunction``: natural and centred forms,
outward rounding) applied to each condition's margin, translated once from
its one sympy definition in :mod:`proofs.conditions` by :func:`to_codac`.
Fixed parameters enter as degenerate intervals (no float arithmetic by
sympy), per-follower parameters as one variable per follower, or one shared
variable when the followers are interchangeable (every per-follower value
that is not free is equal across followers: the per-follower conditions are
then the same function of the scalars and the shared value, so a statement
about follower 0 is exact for all of them).  The contract (classes, the
certificate, the independent re-check by :mod:`proofs.certificate`) is
docs/certify.md.

References
----------
L. Jaulin, M. Kieffer, O. Didrit, E. Walter, *Applied Interval Analysis*,
Springer 2001, ch. 3 (SIVIA).  Guerra et al., IFAC MICNON 2015, sections 2-4
(the conditions, via :mod:`proofs.conditions`).
"""
from __future__ import annotations

import ctypes
import ctypes.util
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import sympy as sp

from . import bounds
from .conditions import specs as condition_specs
from .feasibility import FREE, RANGES
from .params import ParameterError
from .symbols import FOLLOWER, SCALAR, Delta_i

__all__ = ["LibraryMissing", "fpu_restored", "Variable", "Instance", "Leaf", "Paving", "Certification", "MAX_BOXES",
           "EXTRA", "parse_free", "build_problem", "estimate_boxes", "default_resolution",
           "check_resolution", "pave", "certify", "to_codac", "boundary_curves"]

#: Boxes evaluated without ``--yes`` (the estimate of :func:`estimate_boxes` is refused
#: above it, and a run stops there): about 20 s of codac evaluations on one core.
MAX_BOXES = 200_000
#: the pip extra that installs codac and python-flint
EXTRA = "pip install 'formation-hybrid[certify]'"
#: boxes per condition for the per-condition report (each condition alone, in the
#: few variables it reads)
PER_CONDITION_BOXES = 5_000


class LibraryMissing(RuntimeError):
    """codac (or python-flint) is not installed; the message names the extra."""


def _codac():
    try:
        with fpu_restored():
            import codac
    except ImportError:
        raise LibraryMissing(f"certified admissibility needs codac: {EXTRA}") from None
    return codac


def _libm():
    return ctypes.CDLL(ctypes.util.find_library("m"))


@contextmanager
def fpu_restored():
    """Give the floating-point rounding mode back to the caller after codac.

    codac's interval arithmetic switches the processor to upward rounding
    (``fesetround(FE_UPWARD)``) when it is imported and at every operation,
    and leaves it so: afterwards numpy's ``1/3`` rounds up
    (``0x1.5555555555556p-2``), and every float of the process, the
    simulator's and the stores' checksums included, changes in its last bit.
    Every use of codac here runs inside this context; codac sets its own mode
    for its own operations, so nothing of its rigour depends on ours.
    """
    libm = _libm()
    saved = libm.fegetround()
    try:
        yield
    finally:
        libm.fesetround(saved)


@dataclass(frozen=True)
class Variable:
    """One coordinate of the boxes.

    Attributes
    ----------
    name : str
        ``key`` for a scalar or a shared per-follower variable, ``key[i]``
        for follower ``i``'s own.
    key : str
        Parameter key (docs/interfaces.md).
    follower : int, 'all' or None
        ``None`` scalar; ``'all'`` one value shared by the interchangeable
        followers; ``i`` follower ``i``.
    lo, hi : float
        The range (units of the parameter).
    scale : {'lin', 'log'}
        Bisection and resolution in the value or in ``log10`` of it.
    split : bool
        Bisected; ``False`` for a parameter held as a whole interval (the
        paving's ``--free``): a class then holds for all of its values.
    """

    name: str
    key: str
    follower: object
    lo: float
    hi: float
    scale: str = "lin"
    split: bool = True

    def to_dict(self):
        return {"name": self.name, "key": self.key, "follower": self.follower, "lo": self.lo, "hi": self.hi,
                "scale": self.scale, "split": self.split}

    def coord(self, x):
        """Scaled coordinate: ``x`` or ``log10 x``."""
        return math.log10(x) if self.scale == "log" else x

    def middle(self, lo, hi):
        """Bisection point of ``[lo, hi]``: arithmetic, or geometric on a log scale."""
        mid = math.sqrt(lo) * math.sqrt(hi) if self.scale == "log" else 0.5 * (lo + hi)
        return mid if lo < mid < hi else 0.5 * (lo + hi)

    def fraction(self, lo, hi):
        """Width of ``[lo, hi]`` as a fraction of the range, in the scaled coordinate."""
        return (self.coord(hi) - self.coord(lo)) / (self.coord(self.hi) - self.coord(self.lo))


@dataclass
class Instance:
    """One condition for one follower (or a scalar condition), as a function of the variables.

    Attributes
    ----------
    id : str
        ``spec.id`` or ``spec.id[i]``.
    spec : ConditionSpec
    follower : int or None
    margin : sympy.Expr
        ``spec.margin`` with ``Delta_i`` expanded when derived (after eq. 12).
    reads : tuple of int
        Indices of the variables it depends on.
    """

    id: str
    spec: object
    follower: object
    margin: sp.Expr
    reads: tuple
    _fn: object = field(default=None, repr=False)
    _guards: list = field(default_factory=list, repr=False)

    @property
    def strict(self):
        return self.spec.strict


@dataclass(frozen=True)
class Leaf:
    """A piece of the paving.

    Attributes
    ----------
    bounds : tuple of (float, float)
        One interval per variable.
    cls : {'inside', 'outside', 'boundary'}
    condition : str or None
        The refuting condition id of an ``outside`` leaf.
    enclosure : (float, float) or None
        codac's enclosure of that condition's margin over the leaf.
    undecided : tuple of str
        The conditions neither proven nor refuted on a ``boundary`` leaf.
    """

    bounds: tuple
    cls: str
    condition: str = None
    enclosure: tuple = None
    undecided: tuple = ()


@dataclass
class Paving:
    """The result of :func:`pave`.

    Attributes
    ----------
    variables : list of Variable
    instances : list of Instance
    leaves : list of Leaf
        In the order of the bisection tree (depth first, low half first).
    tree : dict
        ``{"split": [dim, value], "low": node, "high": node}`` or
        ``{"leaf": index}``: the leaves cover the root box exactly.
    resolution : float
    boxes : int
        Boxes evaluated.
    limit_reached : bool
        The box limit stopped the bisection; the unfinished pieces are
        ``boundary`` leaves.
    stopped_at_witness : bool
        Stopped at the first ``inside`` leaf (the rest of the root box is
        then not covered by leaves).
    wall_time_s : float
    """

    variables: list
    instances: list
    leaves: list
    tree: dict
    resolution: float
    boxes: int
    limit_reached: bool
    stopped_at_witness: bool
    wall_time_s: float

    def volume(self, leaf):
        """Volume fraction of ``leaf`` in the root box (scaled coordinates, bisected variables)."""
        out = 1.0
        for var, (lo, hi) in zip(self.variables, leaf.bounds):
            if var.split:
                out *= var.fraction(lo, hi)
        return out

    def fractions(self):
        """``{'inside', 'outside', 'boundary'}`` -> volume fraction."""
        out = {"inside": 0.0, "outside": 0.0, "boundary": 0.0}
        for leaf in self.leaves:
            out[leaf.cls] += self.volume(leaf)
        return out

    def counts(self):
        out = {"inside": 0, "outside": 0, "boundary": 0}
        for leaf in self.leaves:
            out[leaf.cls] += 1
        return out

    def refuting(self):
        """Condition id -> number of ``outside`` leaves it refutes."""
        out = {}
        for leaf in self.leaves:
            if leaf.cls == "outside":
                out[leaf.condition] = out.get(leaf.condition, 0) + 1
        return out

    def undecided_conditions(self):
        return sorted({c for leaf in self.leaves if leaf.cls == "boundary" for c in leaf.undecided})


# -- the problem ---------------------------------------------------------------------------------


def parse_free(texts, vp, *, flag="--free"):
    """Parse ``NAME=LO:HI`` ranges of free parameters.

    Parameters
    ----------
    texts : sequence of str
    vp : dict
        Validated parameters (:func:`proofs.params.validate`).
    flag : str
        The option named in messages.

    Returns
    -------
    dict of str to (float, float)

    Raises
    ------
    ParameterError
        Unknown name, given twice, not ``LO:HI``, non-finite, ``LO >= HI``.
    """
    known = [k for k in (*SCALAR, *FOLLOWER) if k in vp or k == "Delta"]
    out = {}
    for text in texts:
        name, sep, rng = str(text).partition("=")
        name = name.strip()
        if not sep or name not in known:
            raise ParameterError(f"{flag} {name or text}", text,
                                 "must be NAME=LO:HI with NAME one of " + ", ".join(known))
        if name in out:
            raise ParameterError(f"{flag} {name}", text, "given twice")
        parts = rng.split(":")
        try:
            lo, hi = (float(p) for p in parts) if len(parts) == 2 else (None, None)
        except ValueError:
            lo = hi = None
        if lo is None:
            raise ParameterError(f"{flag} {name}", rng, "must be LO:HI, two numbers")
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ParameterError(f"{flag} {name}", rng, "LO and HI must be finite")
        if not lo < hi:
            raise ParameterError(f"{flag} {name}", rng, "LO must be below HI")
        out[name] = (lo, hi)
    return out


def _interchangeable(vp, free):
    """Followers are alike when every per-follower value that is not free is equal across them."""
    for key in FOLLOWER:
        if key in free or key not in vp:
            continue
        values = np.asarray(vp[key], float)
        if np.any(values != values[0]):
            return False
    return True


def _scale(name, lo):
    return "log" if RANGES.get(name, (0, 0, "lin"))[2] == "log" and lo > 0 else "lin"


def build_problem(vp, variants, free, *, held=(), conditions=None):
    """Variables and condition instances for boxes of ``free`` parameters.

    Parameters
    ----------
    vp : dict
        Validated parameters; the values of the non-free parameters are held.
    variants : dict
        Complete variants dict.
    free : dict of str to (float, float)
        Parameter key -> range; bisected.
    held : sequence of str
        Keys of ``free`` that are not bisected (a class holds for all their values).
    conditions : sequence of str, optional
        Condition ids to keep (``spec.id`` or ``spec.id[i]``); default all.

    Returns
    -------
    (list of Variable, list of Instance, list of str)
        The variables, the instances, warnings (a free name that no kept
        condition reads).

    Raises
    ------
    ParameterError
        An unknown condition id.
    """
    n = vp["n_followers"]
    shared = _interchangeable(vp, free)
    variables, index = [], {}
    for key, (lo, hi) in free.items():
        followers = [None] if key in SCALAR else (["all"] if shared else list(range(n)))
        for f in followers:
            name = key if f in (None, "all") else f"{key}[{f}]"
            index[(key, f)] = len(variables)
            variables.append(Variable(name, key, f, float(lo), float(hi), _scale(key, lo), key not in held))
    spec_list = condition_specs(variants, n, vp["n_obstacles"])
    known = {s.id for s in spec_list} | {f"{s.id}[{i}]" for s in spec_list if s.per_follower for i in range(n)}
    for cid in conditions or ():
        if cid not in known:
            raise ParameterError("--condition", cid, "unknown condition id; known: "
                                 + ", ".join(s.id for s in spec_list))
    keep = set(conditions or ())
    instances = []
    for spec in spec_list:
        for f in ([None] if not spec.per_follower else ([0] if shared else range(n))):
            cid = spec.id if f is None else f"{spec.id}[{f}]"
            alike = shared and spec.per_follower and any(f"{spec.id}[{i}]" in keep for i in range(n))
            if keep and cid not in keep and spec.id not in keep and not alike:
                continue
            margin = spec.margin
            if spec.per_follower and "Delta" not in vp and "Delta" not in free:
                margin = margin.subs(Delta_i, bounds.Delta.expr)   # namespace's rule, after eq. 12
            reads = sorted({index[k] for k in (_key(s, f if f is not None else None, shared) for s in
                                               margin.free_symbols) if k in index})
            instances.append(Instance(cid, spec, f, margin, tuple(reads)))
    read = {j for inst in instances for j in inst.reads}
    warnings = [f"{v.name}: no {'kept ' if keep else ''}condition depends on it" for j, v in enumerate(variables)
                if j not in read]
    return variables, instances, warnings


_KEY_OF = {sym: key for key, sym in {**SCALAR, **FOLLOWER}.items()}


def _key(symbol, follower, shared):
    key = _KEY_OF[symbol]
    if key in SCALAR:
        return key, None
    return key, ("all" if shared else follower)


# -- sympy -> codac --------------------------------------------------------------------------------


def to_codac(expr, leaf, guards):
    """Translate a sympy expression into a codac expression.

    Parameters
    ----------
    expr : sympy.Expr
    leaf : callable
        Symbol -> codac ``ScalarExpr`` (a variable) or ``Interval`` (a fixed value).
    guards : list
        Appended with ``(sympy expression, strict)`` pairs that must be
        positive for every operation to be defined (``log`` and non-integer
        power arguments, divisors): codac drops the undefined part of a box
        silently, numpy gives ``nan`` there, which fails a condition.

    Returns
    -------
    codac.ScalarExpr or codac.Interval
        An ``Interval`` when no variable occurs.

    Raises
    ------
    TypeError
        A sympy node without a translation.
    """
    c = _codac()

    def go(e):
        if e.is_Symbol:
            return leaf(e)
        if e is sp.pi:
            return c.Interval.pi()
        if e is sp.E:
            return c.exp(c.Interval(1))
        if e.is_Integer:
            return c.Interval(int(e))
        if e.is_Rational:
            return c.Interval(int(e.p)) / c.Interval(int(e.q))
        if e.is_Float:
            return c.Interval(float(e))
        if isinstance(e, sp.Add):
            out = go(e.args[0])
            for a in e.args[1:]:
                out = out + go(a)
            return out
        if isinstance(e, sp.Mul):
            out = go(e.args[0])
            for a in e.args[1:]:
                out = out * go(a)
            return out
        if isinstance(e, sp.Pow):
            base, exp = e.args
            if exp.is_Integer:
                n = int(exp)
                if n < 0:
                    guards.append((sp.Abs(base), True))
                    return c.Interval(1) / (go(base) if n == -1 else
                                            c.sqr(go(base)) if n == -2 else c.pow(go(base), -n))
                return c.sqr(go(base)) if n == 2 else go(base) if n == 1 else c.pow(go(base), n)
            if exp == sp.Rational(1, 2):
                guards.append((base, False))
                return c.sqrt(go(base))
            guards.append((base, True))
            return c.pow(go(base), go(exp))
        unary = {sp.cos: c.cos, sp.sin: c.sin, sp.exp: c.exp, sp.Abs: c.abs}
        if e.func in unary:
            return unary[e.func](go(e.args[0]))
        if e.func is sp.log:
            guards.append((e.args[0], True))
            return c.log(go(e.args[0]))
        if e.func in (sp.Max, sp.Min):
            pick = c.max if e.func is sp.Max else c.min
            out = go(e.args[0])
            for a in e.args[1:]:
                out = pick(out, go(a))
            return out
        raise TypeError(f"no interval translation of {e.func.__name__} in {expr}")

    return go(expr)


class _Compiled:
    """A margin (or guard) as a codac function of the variable vector, or a constant enclosure."""

    def __init__(self, expr, leaf, x, guards):
        c = _codac()
        out = to_codac(expr, leaf, guards)
        self.const = out if isinstance(out, c.Interval) else None
        self.fn = None if self.const is not None else c.AnalyticFunction([x], out)

    def __call__(self, box):
        # codac 2.1's EvalMode.NATURAL alone crashes on log; the default mode (natural and
        # centred forms, intersected) is tighter anyway
        return self.const if self.const is not None else self.fn.eval(box)


def _compile(variables, instances, vp):
    c = _codac()
    x = c.VectorVar(max(len(variables), 1))  # codac needs one coordinate at least
    where = {(v.key, v.follower): j for j, v in enumerate(variables)}
    for inst in instances:
        f = inst.follower

        def leaf(sym, f=f):
            key = _KEY_OF[sym]
            fol = None if key in SCALAR else f
            for k in ((key, fol), (key, "all")):
                if k in where:
                    return x[where[k]]
            value = vp[key] if fol is None else vp[key][fol]
            return c.Interval(float(value))

        guards = []
        inst._fn = _Compiled(inst.margin, leaf, x, guards)
        inst._guards = [(_Compiled(g, leaf, x, []), strict) for g, strict in guards]


def _verdict(inst, box):
    """``(+1 holds | -1 refuted | 0 undecided, (lo, hi))`` of an instance over a codac box."""
    enc = inst._fn(box)
    if enc.is_empty():
        return -1, (math.nan, math.nan)
    lo, hi = enc.lb(), enc.ub()
    if (hi <= 0) if inst.strict else (hi < 0):
        return -1, (lo, hi)
    if (lo > 0) if inst.strict else (lo >= 0):
        for g, strict in inst._guards:
            ge = g(box)
            if ge.is_empty() or not ((ge.lb() > 0) if strict else (ge.lb() >= 0)):
                return 0, (lo, hi)
        return 1, (lo, hi)
    return 0, (lo, hi)


# -- resolution and box counts ------------------------------------------------------------------------


def estimate_boxes(dims, resolution):
    """Boxes to pave one boundary surface across ``dims`` bisected dimensions.

    ``2 d (1/EPS)^(d - 1)``: a hypersurface crossing the unit cube meets about
    ``(1/EPS)^(d-1)`` cells of side ``EPS``, each reached through a few
    bisections; one box when no variable is read.
    """
    if dims == 0:
        return 1.0
    return 2.0 * dims * (1.0 / resolution) ** (dims - 1)


def default_resolution(dims):
    """The finest resolution in ``[1e-3, 1]`` whose :func:`estimate_boxes` is within :data:`MAX_BOXES`."""
    if dims <= 1:
        return 1e-3
    eps = min(1.0, max(1e-3, (MAX_BOXES / (2.0 * dims)) ** (-1.0 / (dims - 1))))
    while estimate_boxes(dims, eps) > MAX_BOXES:   # the power rounds either way in its last bits
        eps = math.nextafter(eps, 2.0)
    return eps


def check_resolution(resolution, dims, yes):
    """Refuse a resolution outside ``(0, 1]`` or one whose box estimate exceeds :data:`MAX_BOXES` without ``yes``.

    Returns
    -------
    (float, float)
        The resolution and the estimate.

    Raises
    ------
    ParameterError
    """
    if resolution is None:
        resolution = default_resolution(dims)
    if isinstance(resolution, bool) or not isinstance(resolution, (int, float)) or not math.isfinite(resolution) \
            or not 0 < resolution <= 1:
        raise ParameterError("--resolution", resolution, "must be a number in (0, 1], a fraction of each range")
    est = estimate_boxes(dims, resolution)
    if est > MAX_BOXES and not yes:
        raise ParameterError("--resolution", resolution,
                             f"about {est:.3g} boxes (2 d (1/EPS)^(d-1) with d = {dims} bisected dimensions), "
                             f"above the limit of {MAX_BOXES}; give a coarser --resolution or --yes")
    return float(resolution), est


# -- branch and prune ------------------------------------------------------------------------------------


def pave(variables, instances, vp, resolution, *, max_boxes=MAX_BOXES, stop_at_witness=False):
    """Branch-and-prune the conjunction of ``instances`` over the box of ``variables``.

    A box is evaluated on the conditions still undecided on its parent (a
    condition proven on a box holds on its pieces); the first refuting one in
    :mod:`proofs.conditions`' order names an ``outside`` leaf.  An undecided
    box is bisected across its widest scaled side among the variables that
    its undecided conditions read, until those sides are at most
    ``resolution`` of their ranges.

    Parameters
    ----------
    variables : list of Variable
    instances : list of Instance
    vp : dict
        Validated parameters (the held values).
    resolution : float
        In ``(0, 1]``, a fraction of each range.
    max_boxes : int
        Boxes evaluated at most; then the unfinished pieces become ``boundary``.
    stop_at_witness : bool
        Stop at the first ``inside`` leaf.

    Returns
    -------
    Paving
    """
    with fpu_restored():
        return _pave(variables, instances, vp, resolution, max_boxes, stop_at_witness)


def _pave(variables, instances, vp, resolution, max_boxes, stop_at_witness):
    c = _codac()
    t0 = time.perf_counter()
    _compile(variables, instances, vp)
    root = tuple((v.lo, v.hi) for v in variables)
    tree = {}
    stack = [(root, tuple(range(len(instances))), tree)]
    leaves, boxes, limit, witness = [], 0, False, False
    while stack:
        bnds, undecided, node = stack.pop()
        if boxes >= max_boxes or witness:
            # what is left becomes boundary leaves, so that the leaves still cover the root box
            limit = limit or not witness
            node["leaf"] = len(leaves)
            leaves.append(Leaf(bnds, "boundary", undecided=tuple(instances[i].id for i in undecided)))
            continue
        boxes += 1
        box = c.IntervalVector([c.Interval(lo, hi) for lo, hi in bnds] or [c.Interval(0.0)])
        left, refuted = [], None
        for i in undecided:
            v, enc = _verdict(instances[i], box)
            if v < 0:
                refuted = (i, enc)
                break
            if v == 0:
                left.append(i)
        if refuted is not None:
            node["leaf"] = len(leaves)
            leaves.append(Leaf(bnds, "outside", instances[refuted[0]].id, refuted[1]))
            continue
        if not left:
            node["leaf"] = len(leaves)
            leaves.append(Leaf(bnds, "inside"))
            witness = stop_at_witness
            continue
        dims = sorted({j for i in left for j in instances[i].reads if variables[j].split})
        widths = [(variables[j].fraction(*bnds[j]), j) for j in dims]
        width, j = max(widths, default=(0.0, None))
        if j is None or width <= resolution:
            node["leaf"] = len(leaves)
            leaves.append(Leaf(bnds, "boundary", undecided=tuple(instances[i].id for i in left)))
            continue
        lo, hi = bnds[j]
        mid = variables[j].middle(lo, hi)
        node["split"] = [j, mid]
        node["low"], node["high"] = {}, {}
        low = bnds[:j] + ((lo, mid),) + bnds[j + 1:]
        high = bnds[:j] + ((mid, hi),) + bnds[j + 1:]
        # depth first, low half first: the stack pops the last pushed
        stack.append((high, tuple(left), node["high"]))
        stack.append((low, tuple(left), node["low"]))
    return Paving(variables, instances, leaves, tree, resolution, boxes, limit, witness, time.perf_counter() - t0)


# -- the certification of a scenario ------------------------------------------------------------------------


@dataclass
class Certification:
    """The answer of :func:`certify`.

    Attributes
    ----------
    verdict : {'infeasible', 'feasible', 'undecided'}
        ``infeasible``: every leaf is ``outside`` (proven); ``feasible``: a
        witness whose ordinary :func:`proofs.check` margins are all positive;
        ``undecided`` at the resolution.
    witness : dict or None
        Parameter key -> value (lists per follower) of the witness.
    witness_min_margin : float or None
        Smallest margin of the ordinary check at the witness.
    undecided_fraction : float
        Volume fraction of ``boundary`` leaves (scaled coordinates).
    undecided_conditions : list of str
    per_condition : list of dict
        ``{"id", "equation", "verdict": everywhere|nowhere|somewhere|undecided,
        "enclosure": [lo, hi] over the whole box, "reads": [names]}``.
    paving : Paving
    warnings : list of str
    estimate : float
        :func:`estimate_boxes` for the bisected dimensions.
    """

    verdict: str
    witness: dict
    witness_min_margin: float
    undecided_fraction: float
    undecided_conditions: list
    per_condition: list
    paving: Paving
    warnings: list
    estimate: float

    def summary(self):
        """JSON types: everything but the leaves."""
        p = self.paving
        return {"verdict": self.verdict, "witness": self.witness, "witness_min_margin": self.witness_min_margin,
                "undecided_fraction": self.undecided_fraction, "undecided_conditions": self.undecided_conditions,
                "per_condition": self.per_condition, "variables": [v.to_dict() for v in p.variables],
                "resolution": p.resolution, "estimate": self.estimate, "boxes_evaluated": p.boxes,
                "leaves": p.counts(), "volume": p.fractions(), "refuting": p.refuting(),
                "limit_reached": p.limit_reached, "stopped_at_witness": p.stopped_at_witness,
                "wall_time_s": p.wall_time_s, "warnings": self.warnings}


def default_free(vp):
    """The parameters the paper leaves open (:data:`proofs.feasibility.FREE`) with their search ranges."""
    return {key: RANGES[key][:2] for key in FREE if key in vp}


def witness_params(vp, variables, point):
    """A parameter dict (docs/interfaces.md) with the variables at ``point``."""
    out = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in vp.items() if k != "defaults"}
    for var, x in zip(variables, point):
        if var.follower is None:
            out[var.key] = float(x)
        else:
            values = list(out.get(var.key, [0.0] * vp["n_followers"]))
            if var.follower == "all":
                values = [float(x)] * vp["n_followers"]
            else:
                values[var.follower] = float(x)
            out[var.key] = values
    return out


def _ordinary_min_margin(params, variants, ids):
    from .check import check   # check imports feasibility; certify is imported lazily by proofs
    res = check(params, variants, lemmas=False, feasibility=False)
    chosen = [cnd for cnd in res.conditions if ids is None or cnd.id in ids]
    return min(cnd.margin for cnd in chosen) if chosen else math.inf


def _midpoint(variables, bnds):
    return [var.middle(lo, hi) for var, (lo, hi) in zip(variables, bnds)]


def per_condition(vp, variables, instances, resolution):
    """Each condition alone over the root box: everywhere, nowhere, somewhere or undecided."""
    c = _codac()
    out = []
    for inst in instances:
        with fpu_restored():
            if inst._fn is None:
                _compile(variables, [inst], vp)
            root = c.IntervalVector([c.Interval(v.lo, v.hi) for v in variables] or [c.Interval(0.0)])
            v, enc = _verdict(inst, root)
        if v > 0:
            verdict = "everywhere"
        elif v < 0:
            verdict = "nowhere"
        else:
            # alone, a condition reads few variables: a finer resolution costs little
            dims = sum(1 for j in inst.reads if variables[j].split)
            alone = pave(variables, [inst], vp, min(resolution, default_resolution(dims)),
                         max_boxes=PER_CONDITION_BOXES, stop_at_witness=True)
            counts = alone.counts()
            verdict = "somewhere" if counts["inside"] else "nowhere" if counts["outside"] == len(alone.leaves) \
                else "undecided"
        out.append({"id": inst.id, "equation": inst.spec.equation, "verdict": verdict,
                    "enclosure": [enc[0], enc[1]], "reads": [variables[j].name for j in inst.reads]})
    return out


def certify(vp, variants, free=None, *, resolution=None, yes=False, conditions=None, stop_at_witness=True,
            held=(), report_conditions=True):
    """Decide the conjunction of the admissibility conditions over a box, with a proof or a witness.

    Parameters
    ----------
    vp : dict
        Validated parameters (:func:`proofs.params.validate`).
    variants : dict
        Complete variants dict.
    free : dict of str to (float, float), optional
        Ranges of the free parameters; default :func:`default_free` (the
        parameters the paper leaves open, with the ranges of
        :mod:`proofs.feasibility`).
    resolution : float, optional
        Fraction of each range; default :func:`default_resolution`.
    yes : bool
        Accept an estimate above :data:`MAX_BOXES` (the run may then
        evaluate up to four times the estimate).
    conditions : sequence of str, optional
        Only these condition ids (default all).
    stop_at_witness : bool
        Stop at the first inside box (the question is whether one exists).
    held : sequence of str
        Free keys held as whole intervals (not bisected).
    report_conditions : bool
        Also decide each condition alone (:func:`per_condition`).

    Returns
    -------
    Certification

    Raises
    ------
    ParameterError
        Bad resolution or estimate above the limit, unknown condition id.
    LibraryMissing
        codac is not installed.
    """
    _codac()
    free = default_free(vp) if free is None else free
    variables, instances, warnings = build_problem(vp, variants, free, held=held, conditions=conditions)
    dims = len({j for inst in instances for j in inst.reads if variables[j].split})
    resolution, est = check_resolution(resolution, dims, yes)
    limit = MAX_BOXES if not yes else max(MAX_BOXES, int(min(4 * est, 1e9)))
    paving = pave(variables, instances, vp, resolution, max_boxes=limit, stop_at_witness=stop_at_witness)
    ids = None
    if conditions:
        # exact ids; with interchangeable followers follower 0 stood for all of them
        alike = _interchangeable(vp, free)
        ids = {inst.id if inst.follower is None or not alike else f"{inst.spec.id}[{i}]"
               for inst in instances for i in range(vp["n_followers"])}
    witness, wmargin = None, None
    candidates = [lf for lf in paving.leaves if lf.cls == "inside"] + \
                 [lf for lf in paving.leaves if lf.cls == "boundary"][:50]
    for lf in candidates:
        params = witness_params(vp, variables, _midpoint(variables, lf.bounds))
        m = _ordinary_min_margin(params, variants, ids)
        if m > 0:
            witness, wmargin = params, float(m)
            break
    fr = paving.fractions()
    if witness is not None:
        verdict = "feasible"
    elif all(lf.cls == "outside" for lf in paving.leaves):
        verdict = "infeasible"
    else:
        verdict = "undecided"
    per = per_condition(vp, variables, instances, resolution) if report_conditions else []
    return Certification(verdict, witness, wmargin, fr["boundary"], paving.undecided_conditions(), per, paving,
                         warnings, est)


def boundary_curves(vp, variables, instances, xname, yname, n=400):
    """Closed-form zero sets ``margin = 0`` in the ``(xname, yname)`` plane, for drawing.

    The held parameters are substituted by their values (floats: a drawing,
    not a proof); sympy solves each instance that reads both names (or one)
    for ``yname`` (else ``xname``).

    Returns
    -------
    list of (str, ndarray, ndarray)
        Condition id, x values, y values (``nan`` outside the plane).
    """
    names = {v.name: v for v in variables}
    X, Y = sp.Symbol(xname, real=True), sp.Symbol(yname, real=True)
    out = []
    vx, vy = names[xname], names[yname]
    xs = np.geomspace(vx.lo, vx.hi, n) if vx.scale == "log" else np.linspace(vx.lo, vx.hi, n)
    ys = np.geomspace(vy.lo, vy.hi, n) if vy.scale == "log" else np.linspace(vy.lo, vy.hi, n)
    for inst in instances:
        read = {variables[j].name for j in inst.reads}
        if not read & {xname, yname} or read - {xname, yname}:
            continue
        subs = {}
        for sym in inst.margin.free_symbols:
            key = _KEY_OF[sym]
            f = None if key in SCALAR else inst.follower
            name = key if f is None or names.get(key) else f"{key}[{f}]"
            if name == xname:
                subs[sym] = X
            elif name == yname:
                subs[sym] = Y
            else:
                subs[sym] = sp.Float(vp[key] if f is None else vp[key][f])
        expr = inst.margin.subs(subs)
        for target, other, grid in ((Y, X, xs), (X, Y, ys)):
            if target not in expr.free_symbols:
                continue
            try:
                sols = sp.solve(sp.Eq(expr, 0), target)
            except (NotImplementedError, ValueError):
                continue
            for sol in sols:
                fn = sp.lambdify(other, sol, "numpy")
                with np.errstate(all="ignore"):
                    vals = np.broadcast_to(np.asarray(fn(grid), float), grid.shape).copy()
                pair = (grid, vals) if target is Y else (vals, grid)
                out.append((inst.id, *pair))
            break
    return out
