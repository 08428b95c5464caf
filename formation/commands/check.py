"""``formation check``: the paper's admissibility conditions, lemma checks and derived bounds."""

from __future__ import annotations

import argparse
import sys

from .. import common

__all__ = ["NAME", "register", "run", "write_check"]

NAME = "check"


def register(subparsers) -> argparse.ArgumentParser:
    """Add ``formation check``."""
    p = subparsers.add_parser(NAME, help="admissibility conditions and derived bounds",
                              description="Check SCENARIO against the paper's conditions; exit 1 if one "
                                          "fails, 2 if the input is unusable.")
    common.add_scenario_argument(p)
    common.add_scenario_options(p, semantics=False, duration=False, seed=False)
    common.add_json_option(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Check ``args.scenario``; 0 when every admissibility condition holds, else 1."""
    import proofs

    sc = common.load_scenario(args)
    return write_check(proofs.check(sc.params, sc.variants), args.json)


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
