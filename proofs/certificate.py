"""Certificates of a paving, and their re-check with a second interval library.

:func:`write` records a :class:`proofs.certify.Certification` as
``certificate.json``: the fixed parameters, the variables and their ranges,
the bisection tree whose leaves cover the root box, and for every leaf its
class with the condition and codac's enclosure of the margin that decide it.
:func:`verify` trusts none of that: it rebuilds the margins from their one
definition in :mod:`proofs.conditions`, walks the tree (so the leaves cover
the root box by construction), and re-evaluates every claim with mpmath's
interval arithmetic ``mpmath.iv`` (128-bit endpoints, directed rounding;
pure Python, an implementation independent of codac's C++): an ``outside``
leaf's condition must be refuted over the leaf, an ``inside`` leaf's
conditions must all hold over it, a witness's margins must be positive.  A
leaf the first evaluation does not decide (the two libraries' enclosures
differ) is bisected by the re-check itself, across the variables the
condition reads, up to :data:`PIECES` evaluations: the claim is confirmed
when every piece confirms it.  An operation undefined on part of a box
(``log`` of a negative number) confirms nothing, so the re-check is
conservative.

python-flint's ``arb`` was tried first: its balls store the radius with a
30-bit magnitude, which overshoots a box end (``delta - lambda`` over
``delta <= 1 <= lambda`` encloses ``[-999.999, +1.7e-6]``), so it cannot
confirm a refutation that touches the boundary at a box corner, as
``x < y`` over ranges split at the same point does.  Format and rules:
docs/certify.md.

References
----------
F. Johansson et al., mpmath, interval arithmetic (``mpmath.iv``),
https://mpmath.org/doc/current/contexts.html#arbitrary-precision-interval-arithmetic-iv
"""
from __future__ import annotations

import json
import math

import numpy as np
import sympy as sp
from hybrid.jsonio import dumps

from . import bounds
from .conditions import specs as condition_specs
from .params import ParameterError, validate, validate_variants
from .symbols import FOLLOWER, SCALAR, Delta_i

__all__ = ["FORMAT", "VERSION", "CertificateError", "document", "write", "load", "verify", "Verification",
           "to_iv"]

FORMAT = "formation-hybrid admissibility certificate"
VERSION = 1
#: bits of the interval endpoints of the re-check
PRECISION = 128
#: interval evaluations allowed per claim (a leaf and one condition) when the re-check bisects
PIECES = 4096
#: the re-check stops after this many unconfirmed claims (each costs up to PIECES evaluations)
MAX_FAILURES = 20


class CertificateError(ValueError):
    """A file that is not a readable certificate (the message names the file and the field)."""


def _iv():
    # mpmath comes with sympy; a fresh context keeps the precision local
    from mpmath import iv

    ctx = type(iv)()
    ctx.prec = PRECISION
    return ctx


def _node(tree, leaves):
    """The tree with each leaf's record inline (depth first, low half first)."""
    if "leaf" in tree:
        lf = leaves[tree["leaf"]]
        out = {"class": lf.cls, "bounds": [list(b) for b in lf.bounds]}
        if lf.cls == "outside":
            out["condition"], out["enclosure"] = lf.condition, list(lf.enclosure)
        elif lf.cls == "boundary":
            out["undecided"] = list(lf.undecided)
        return out
    return {"split": tree["split"], "low": _node(tree["low"], leaves), "high": _node(tree["high"], leaves)}


def document(cert, *, scenario, vp, variants):
    """The certificate of ``cert`` as JSON types (docs/certify.md).

    Parameters
    ----------
    cert : proofs.certify.Certification
    scenario : str
        Its name (recorded, not checked).
    vp : dict
        Validated parameters the paving held.
    variants : dict
    """
    p = cert.paving
    params = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in vp.items() if k != "defaults"}
    return {"format": FORMAT, "version": VERSION, "scenario": scenario, "variants": dict(variants),
            "params": params, "variables": [v.to_dict() for v in p.variables],
            "conditions": [{"id": i.id, "spec": i.spec.id, "follower": i.follower, "op": i.spec.op,
                            "margin": str(i.margin)} for i in p.instances],
            "resolution": p.resolution, "verdict": cert.verdict, "witness": cert.witness,
            "stopped_at_witness": p.stopped_at_witness, "limit_reached": p.limit_reached,
            "leaves": p.counts(), "tree": _node(p.tree, p.leaves)}


def write(path, cert, *, scenario, vp, variants):
    """Write ``certificate.json`` (the project's JSON policy: non-finite numbers as ``null``)."""
    from hybrid.atomic import atomic_write_text

    atomic_write_text(path, dumps(document(cert, scenario=scenario, vp=vp, variants=variants), indent=1) + "\n")


def load(path):
    """Read a certificate file.

    Raises
    ------
    CertificateError
        Unreadable, not JSON, or not this format.
    """
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
    except OSError as exc:
        raise CertificateError(f"{path}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise CertificateError(f"{path}: not JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise CertificateError(f"{path}: field 'format' is not {FORMAT!r}")
    if doc.get("version") != VERSION:
        raise CertificateError(f"{path}: field 'version' = {doc.get('version')!r}, this toolkit reads {VERSION}")
    for key in ("params", "variants", "variables", "conditions", "tree", "verdict"):
        if key not in doc:
            raise CertificateError(f"{path}: field {key!r} is missing")
    return doc


# -- sympy -> mpmath.iv ------------------------------------------------------------------------------


def to_iv(expr, leaf, ctx):
    """Evaluate a sympy expression in interval arithmetic (``mpmath.iv``).

    Parameters
    ----------
    expr : sympy.Expr
    leaf : callable
        Symbol -> interval of ``ctx``.
    ctx : mpmath interval context

    Returns
    -------
    mpmath interval or None
        An enclosure; ``None`` where an operation is undefined on part of
        the intervals (``log`` or a fractional power of a negative number).

    Raises
    ------
    TypeError
        A sympy node without a translation.
    """
    from mpmath.libmp import ComplexResult

    def go(e):
        if e.is_Symbol:
            return leaf(e)
        if e is sp.pi:
            return ctx.pi
        if e is sp.E:
            return ctx.exp(ctx.mpf(1))
        if e.is_Integer:
            return ctx.mpf(int(e))
        if e.is_Rational:
            return ctx.mpf(int(e.p)) / int(e.q)
        if e.is_Float:
            return ctx.mpf(float(e))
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
            return go(base) ** (int(exp) if exp.is_Integer else go(exp))
        if e.func is sp.Abs:
            return abs(go(e.args[0]))
        if e.func in (sp.cos, sp.sin, sp.exp, sp.log):
            return getattr(ctx, e.func.__name__)(go(e.args[0]))
        if e.func in (sp.Max, sp.Min):
            # max and min are monotone in each argument: ends of the ends
            pick = max if e.func is sp.Max else min
            vals = [go(a) for a in e.args]
            return ctx.mpf([pick(v.a for v in vals).a, pick(v.b for v in vals).b])
        raise TypeError(f"no interval translation of {e.func.__name__} in {expr}")

    try:
        return go(expr)
    except (ComplexResult, ZeroDivisionError, ValueError):
        return None


class Verification:
    """What :func:`verify` found.

    Attributes
    ----------
    failures : list of str
        One line per claim that the re-check does not confirm.
    checked : dict
        ``{"outside", "inside", "boundary", "witness"}`` -> claims re-checked
        (boundary leaves claim nothing and are only counted).
    verdict : str
        The certificate's verdict.
    stopped : bool
        The re-check stopped at ``max_failures`` unconfirmed claims.
    conditions : list of str
        The conditions the claims are about (a certificate made with
        ``--condition`` proves things about those only).
    """

    def __init__(self, verdict):
        self.failures, self.verdict, self.stopped, self.conditions = [], verdict, False, []
        self.checked = {"outside": 0, "inside": 0, "boundary": 0, "witness": 0}

    @property
    def ok(self):
        return not self.failures


def _margins(doc, path):
    """Instance id -> (sympy margin from proofs.conditions, follower, strict)."""
    try:
        vp = validate(doc["params"])
        variants = validate_variants(doc["variants"])
    except ParameterError as exc:
        raise CertificateError(f"{path}: {exc}") from None
    n = vp["n_followers"]
    out = {}
    for spec in condition_specs(variants, n, vp["n_obstacles"]):
        for f in ([None] if not spec.per_follower else range(n)):
            m = spec.margin
            free_keys = {v.get("key") for v in doc["variables"] if isinstance(v, dict)}
            if spec.per_follower and "Delta" not in vp and "Delta" not in free_keys:
                m = m.subs(Delta_i, bounds.Delta.expr)
            out[spec.id if f is None else f"{spec.id}[{f}]"] = (m, f, spec.op in ("<", ">"))
    return vp, out


def verify(path_or_doc, path="certificate", max_failures=MAX_FAILURES):
    """Re-check every claim of a certificate with ``mpmath.iv``.

    Parameters
    ----------
    path_or_doc : str, path-like or dict
        The file (read by :func:`load`) or its document.
    path : str
        The name used in messages when a document is given.
    max_failures : int
        Stop after this many unconfirmed claims (``Verification.stopped``).

    Returns
    -------
    Verification

    Raises
    ------
    CertificateError
        A malformed certificate (a field of the wrong shape).
    """
    ctx = _iv()
    if isinstance(path_or_doc, dict):
        doc = path_or_doc
    else:
        path = str(path_or_doc)
        doc = load(path)
    vp, margins = _margins(doc, path)
    res = Verification(doc["verdict"])
    try:
        variables = [(v["key"], v["follower"], float(v["lo"]), float(v["hi"])) for v in doc["variables"]]
    except (KeyError, TypeError, ValueError):
        raise CertificateError(f"{path}: field 'variables' must list key, follower, lo, hi") from None
    if any(f == "all" for _, f, _, _ in variables):
        # one shared variable stands for every follower only when they are alike otherwise
        free = {k for k, *_ in variables}
        for key in FOLLOWER:
            if key in vp and key not in free and np.any(np.asarray(vp[key]) != np.asarray(vp[key])[0]):
                res.failures.append(f"variable shared by the followers, but {key} differs between them")
    where = {(k, f): j for j, (k, f, _, _) in enumerate(variables)}
    log_scale = [isinstance(v, dict) and v.get("scale") == "log" and float(v["lo"]) > 0 for v in doc["variables"]]
    key_of = {sym: key for key, sym in {**SCALAR, **FOLLOWER}.items()}
    listed = {}
    for c in doc["conditions"]:
        cid = c.get("id") if isinstance(c, dict) else None
        if cid not in margins:
            res.failures.append(f"condition {cid!r} is not an admissibility condition of proofs.conditions")
            continue
        if c.get("margin") != str(margins[cid][0]):
            res.failures.append(f"condition {cid}: recorded margin {c.get('margin')!r} is not proofs' "
                                f"{str(margins[cid][0])!r}")
        listed[cid] = margins[cid]
    res.conditions = list(listed)

    def evaluate(cid, encs):
        m, f, _ = margins[cid]

        def leaf(sym):
            key = key_of[sym]
            fol = None if key in SCALAR else f
            for k in ((key, fol), (key, "all")):
                if k in where:
                    return encs[where[k]]
            if key not in vp:
                raise CertificateError(f"{path}: condition {cid} reads {key}, neither free nor given")
            return ctx.mpf(float(vp[key] if fol is None else vp[key][fol]))

        return to_iv(m, leaf, ctx)

    def refutes(cid, enc):
        return enc is not None and ((enc.b <= 0) if margins[cid][2] else (enc.b < 0))

    def holds(cid, enc):
        return enc is not None and ((enc.a > 0) if margins[cid][2] else (enc.a >= 0))

    def reads(cid):
        m, f, _ = margins[cid]
        out = set()
        for sym in m.free_symbols:
            key = key_of[sym]
            fol = None if key in SCALAR else f
            out |= {where[k] for k in ((key, fol), (key, "all")) if k in where}
        return sorted(out)

    def proven(test, cid, box):
        # bisect across the variables the margin reads until every piece passes `test`
        dims, stack, spent = reads(cid), [box], 0
        while stack:
            piece = stack.pop()
            spent += 1
            enc = evaluate(cid, [ctx.mpf([float(lo), float(hi)]) for lo, hi in piece])
            if test(cid, enc):
                continue
            if spent + len(stack) >= PIECES or not dims:
                return False, enc
            j = max(dims, key=lambda d: (math.log(piece[d][1] / piece[d][0]) if log_scale[d]
                                         else piece[d][1] - piece[d][0]))
            lo, hi = piece[j]
            mid = math.sqrt(lo) * math.sqrt(hi) if log_scale[j] else 0.5 * (lo + hi)
            if not lo < mid < hi:
                return False, enc
            stack += [piece[:j] + [(lo, mid)] + piece[j + 1:], piece[:j] + [(mid, hi)] + piece[j + 1:]]
        return True, None

    def walk(node, box, trail):
        if len(res.failures) >= max_failures:
            res.stopped = True
            return
        if not isinstance(node, dict):
            raise CertificateError(f"{path}: tree node {trail} is not an object")
        if "split" in node:
            try:
                j, value = int(node["split"][0]), float(node["split"][1])
                lo, hi = box[j]
            except (TypeError, ValueError, IndexError, KeyError):
                raise CertificateError(f"{path}: tree node {trail}: 'split' must be [dimension, value]") from None
            if not lo < value < hi:
                res.failures.append(f"tree node {trail}: split {value!r} of dimension {j} not inside "
                                    f"[{lo!r}, {hi!r}]")
                return
            walk(node.get("low"), box[:j] + [(lo, value)] + box[j + 1:], trail + "L")
            walk(node.get("high"), box[:j] + [(value, hi)] + box[j + 1:], trail + "H")
            return
        cls = node.get("class")
        recorded = node.get("bounds")
        if recorded is not None and [list(map(float, b)) for b in recorded] != [list(b) for b in box]:
            res.failures.append(f"leaf {trail}: recorded bounds {recorded} are not the tree's {box}")
            return
        if cls == "outside":
            res.checked["outside"] += 1
            cid = node.get("condition")
            if cid not in listed:
                res.failures.append(f"leaf {trail}: refuting condition {cid!r} is not listed")
                return
            stored = node.get("enclosure")
            if stored is not None:
                # the certificate's own claim (codac's enclosure) must refute too
                try:
                    lo, hi = (float(v) for v in stored)
                except (TypeError, ValueError):
                    lo, hi = math.nan, math.nan
                if not (lo <= hi and refutes(cid, ctx.mpf([lo, hi]))):
                    res.failures.append(f"leaf {trail} {box}: the recorded enclosure {stored} of {cid} "
                                        "does not refute it")
                    return
            ok, enc = proven(refutes, cid, box)
            if not ok:
                res.failures.append(f"leaf {trail} {box}: {cid} is not refuted, its margin encloses {enc}")
        elif cls == "inside":
            res.checked["inside"] += 1
            for cid in listed:
                ok, enc = proven(holds, cid, box)
                if not ok:
                    res.failures.append(f"leaf {trail} {box}: {cid} is not proven, its margin encloses {enc}")
                    return
        elif cls == "boundary":
            res.checked["boundary"] += 1
            if doc["verdict"] == "infeasible":
                res.failures.append(f"leaf {trail}: a boundary leaf in a certificate of infeasibility")
        else:
            res.failures.append(f"leaf {trail}: class {cls!r} is not inside, outside or boundary")

    root = [(lo, hi) for _, _, lo, hi in variables]
    if not all(math.isfinite(lo) and math.isfinite(hi) and lo < hi for lo, hi in root):
        res.failures.append(f"root box {root}: ends must be finite with lo < hi")
    else:
        walk(doc["tree"], root, "R")
    witness = doc.get("witness")
    if doc["verdict"] == "feasible":
        if not isinstance(witness, dict):
            res.failures.append("verdict feasible without a witness")
        else:
            res.checked["witness"] = 1
            for cid in listed:
                m, f, _ = margins[cid]
                point = {**vp, **{k: (np.asarray(v, float) if isinstance(v, list) else v)
                                  for k, v in witness.items()}}

                def leaf(sym, f=f, point=point):
                    key = key_of[sym]
                    return ctx.mpf(float(point[key] if key in SCALAR else point[key][f]))

                if not holds(cid, to_iv(m, leaf, ctx)):
                    res.failures.append(f"witness: {cid} does not hold")
    elif doc["verdict"] not in ("infeasible", "undecided"):
        res.failures.append(f"verdict {doc['verdict']!r} is not infeasible, feasible or undecided")
    return res
