"""``formation check``: the paper's admissibility conditions, lemma checks and derived bounds.

With ``--certify`` the conjunction of the conditions is decided over a box of
parameters by interval branch-and-prune (:mod:`proofs.certify`), and
``--verify-certificate FILE`` re-checks a certificate with a second interval
library (:mod:`proofs.certificate`); the contract is docs/certify.md.
"""

from __future__ import annotations

import argparse
import sys
from contextlib import nullcontext

from .. import common

__all__ = ["NAME", "register", "run", "write_check", "run_certify", "write_certification", "verify_certificate"]

NAME = "check"


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``formation check``."""
    p = subparsers.add_parser(NAME, help="admissibility conditions and derived bounds",
                              description="Check SCENARIO against the paper's conditions; exit 1 if one "
                                          "fails, 2 if the input is unusable.")
    # optional: --verify-certificate FILE needs no scenario
    p.add_argument("scenario", metavar="SCENARIO", nargs="?", help="'paper' or a path to a TOML file")
    common.add_scenario_options(p, semantics=False, duration=False, seed=False)
    common.add_json_option(p)
    c = p.add_argument_group("certified admissibility (docs/certify.md; needs pip install "
                             "'formation-hybrid[certify]')")
    c.add_argument("--certify", action="store_true",
                   help="prove, by interval branch-and-prune, whether the conditions can hold together over a box "
                        "of parameters: infeasible (proven), feasible (a witness) or undecided; exit 0 feasible, "
                        "1 infeasible or undecided")
    c.add_argument("--free", action="append", default=[], metavar="NAME=LO:HI",
                   help="a free parameter and its range (repeatable; default: the parameters the paper leaves "
                        "open, with the joint-feasibility search ranges)")
    c.add_argument("--condition", action="append", default=[], metavar="ID",
                   help="decide only these conditions (repeatable; default all)")
    c.add_argument("--resolution", type=float, default=None, metavar="EPS",
                   help="smallest box side, a fraction of each range (default: the finest whose estimated "
                        "box count is within the limit)")
    c.add_argument("--out", default=None, metavar="DIR", help="write certificate.json and certify.json into DIR")
    c.add_argument("--force", action="store_true", help="replace DIR even if it is a folder of another kind")
    c.add_argument("--yes", action="store_true", help="go on above the limit on the estimated box count")
    c.add_argument("--verify-certificate", default=None, metavar="FILE",
                   help="re-check FILE with mpmath's interval arithmetic; exit 1 where a claim is not confirmed")
    return p


def run(args: argparse.Namespace) -> int:
    """Check ``args.scenario``; 0 when every admissibility condition holds, else 1."""
    if args.verify_certificate is not None:
        if args.scenario is not None or args.certify:
            raise common.UsageError("--verify-certificate FILE takes no SCENARIO and no --certify")
        return verify_certificate(args.verify_certificate)
    if args.scenario is None:
        raise common.UsageError("SCENARIO is required ('paper' or a TOML file)")
    if args.certify:
        return run_certify(args)
    for flag in ("free", "condition", "resolution", "out", "yes"):
        if getattr(args, flag):
            raise common.UsageError(f"--{flag} applies to --certify only")
    import proofs

    sc = common.load_scenario(args)
    return write_check(proofs.check(sc.params, sc.variants), args.json)


def run_certify(args: argparse.Namespace) -> int:
    """``formation check SCENARIO --certify``: 0 feasible (witness), 1 infeasible or undecided."""
    from hybrid.atomic import atomic_write_text
    from hybrid.jsonio import dumps
    from proofs import certificate
    from proofs import certify as certify_mod
    from proofs.params import validate, validate_variants

    sc = common.load_scenario(args)
    vp = validate(sc.params)
    variants = validate_variants(sc.variants)
    free = certify_mod.parse_free(args.free, vp) if args.free else None
    out_ctx = common.output_dir(args, "certify") if args.out is not None else nullcontext(None)
    with out_ctx as tmp:   # the destination is checked before the work
        try:
            cert = certify_mod.certify(vp, variants, free, resolution=args.resolution, yes=args.yes,
                                       conditions=args.condition or None)
        except certify_mod.LibraryMissing as exc:
            raise common.UsageError(str(exc)) from None
        for text in cert.warnings:
            print(f"formation: warning: {text}", file=sys.stderr)
        summary = {"scenario": sc.name, **cert.summary()}
        if tmp is not None:
            certificate.write(tmp / "certificate.json", cert, scenario=sc.name, vp=vp, variants=variants)
            atomic_write_text(tmp / "certify.json", dumps(summary, indent=2) + "\n")
    if args.json:
        common.print_json(summary)
    else:
        write_certification(cert, sys.stdout)
        if args.out is not None:
            print(f"wrote {args.out}/certificate.json (re-check: formation check --verify-certificate "
                  f"{args.out}/certificate.json)")
    return 0 if cert.verdict == "feasible" else 1


def write_certification(cert, out) -> None:
    """The text report of a :class:`proofs.certify.Certification`."""
    p = cert.paving
    w = out.write
    w("certified admissibility over " + ", ".join(f"{v.name} in [{v.lo:g}, {v.hi:g}]" for v in p.variables)
      + f"\n  resolution {p.resolution:.3g} of each range; {p.boxes} boxes evaluated in {p.wall_time_s:.2f} s; "
      + ", ".join(f"{n} {k}" for k, n in p.counts().items()) + " leaves\n")
    if cert.verdict == "infeasible":
        w("  INFEASIBLE, proven: every box is refuted by a condition ("
          + ", ".join(f"{cid}: {n} box{'es' if n > 1 else ''}" for cid, n in p.refuting().items()) + ")\n")
    elif cert.verdict == "feasible":
        w(f"  FEASIBLE: witness {cert.witness}\n  re-checked by the ordinary check: smallest margin "
          f"{cert.witness_min_margin:.6g} > 0\n")
    else:
        w(f"  UNDECIDED at this resolution: volume fraction {cert.undecided_fraction:.3g} in boundary boxes, "
          f"conditions involved: {', '.join(cert.undecided_conditions)}"
          + (" (box limit reached)" if p.limit_reached else "") + "\n")
    if cert.per_condition:
        w("\neach condition alone over the box\n")
        width = max(len(c["id"]) for c in cert.per_condition)
        for c in cert.per_condition:
            lo, hi = c["enclosure"]
            w(f"  {c['id'].ljust(width)}  {c['verdict']:<10}  margin in [{lo:.6g}, {hi:.6g}]"
              + (f"  (reads {', '.join(c['reads'])})" if c["reads"] else "") + "\n")


def verify_certificate(path) -> int:
    """``formation check --verify-certificate FILE``: 0 when every claim is confirmed, else 1."""
    from proofs import certificate

    try:
        res = certificate.verify(path)
    except certificate.CertificateError as exc:
        raise common.UsageError(str(exc)) from None
    checked = ", ".join(f"{n} {k}" for k, n in res.checked.items())
    if res.ok:
        print(f"{path}: verified with mpmath.iv ({checked}); verdict {res.verdict} confirmed for the "
              f"{len(res.conditions)} conditions it lists")
        return 0
    print(f"{path}: NOT verified: {len(res.failures)} claim(s) not confirmed ({checked})"
          + ("; stopped there" if res.stopped else ""))
    for line in res.failures:
        print(f"  {line}")
    return 1


def write_check(res, as_json: bool, out=None) -> int:
    """Print a :class:`proofs.CheckResult` and return the exit status.

    Parameters
    ----------
    res : proofs.CheckResult
    as_json : bool
        Print the JSON document (``res.to_dict()`` under the project's JSON
        policy) instead of the tables.
    out : file-like, optional
        Default ``sys.stdout``.

    Returns
    -------
    int
        0 when every admissibility condition holds, 1 when one fails.  Lemma
        checks are reported but do not set the status: some of them test the
        paper's own hypotheses and fail for every parameter set
        (``dW_ca_estimate_unconditional``).
    """
    out = sys.stdout if out is None else out
    if as_json:
        common.print_json(res.to_dict(), out)
        return 0 if res.holds else 1
    w = out.write
    w("variants: " + ", ".join(f"{k}={v}" for k, v in res.variants.items()) + "\n\n")
    w("derived quantities\n")
    for key, value in res.derived.items():
        w(f"  {key} = {value}\n")
    w("\nadmissibility conditions\n" + res.table() + "\n\n")
    w("lemma checks\n")
    for lem in res.lemmas:
        verdict = ("holds (proven)" if lem.proven else "holds (searched)") if lem.holds else \
            f"FAILS by {lem.violation:.6g} at {lem.counterexample}"
        w(f"  {lem.id} [{lem.equation}]: {verdict}\n    {lem.argument}\n")
    f = res.feasibility
    w("\njoint feasibility over " + ", ".join(f.free) + "\n")
    if f.feasible:
        w(f"  feasible; example: {f.example}\n")
    else:
        w("  NOT feasible; contradictions:\n")
        for c in f.contradictions:
            kind = "fails for every choice of the free parameters" if c["kind"] == "fixed" \
                else "cannot hold together"
            w(f"    {', '.join(c['conditions'])}: {kind}\n")
        w(f"  best choice for the other conditions: {f.example}\n")
    w(f"  ({f.method})\n")
    failed = res.failed
    w(f"\n{len(failed)} of {len(res.conditions)} conditions fail"
      + (f": {', '.join(failed)}" if failed else "") + "\n")
    return 0 if res.holds else 1
